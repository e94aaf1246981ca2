# One image for every covnav service; compose.yaml picks the service by its command.
# The dependencies come from the runtime lock (pinned, hashed); then covnav itself goes in without
# them, built with the locked setuptools, and not editable, and its sources are removed: the image runs the installed package only
# (worlds, scenarios and compose.yaml are package data), so `covnav up` and `covnav demo` work in it.
FROM python:3.11-slim
WORKDIR /src
COPY requirements.txt requirements-build.txt ./
RUN pip install --no-cache-dir --require-hashes -r requirements.txt
COPY pyproject.toml README.md ./
COPY common ./common
COPY services ./services
COPY bench ./bench
# the build backend from its own lock too (build isolation would take the newest setuptools)
RUN pip install --no-cache-dir --require-hashes -r requirements-build.txt \
    && pip install --no-cache-dir --no-deps --no-build-isolation . && rm -rf /src
WORKDIR /app
ENTRYPOINT []
CMD ["covnav", "--help"]
