# One image for every covnav service; compose.yaml picks the service by its command.
FROM python:3.11-slim
WORKDIR /app
COPY pyproject.toml README.md ./
COPY common ./common
COPY services ./services
RUN pip install --no-cache-dir .
ENTRYPOINT []
CMD ["covnav", "--help"]
