# gaitdash in a container. Until the server exists (issue 4) the service runs the
# built-in simulator and analysis once and leaves the results in the data volume.
services:
  gaitdash:
    image: python:3.11-slim
    working_dir: /app
    volumes:
      - ./:/app:ro
      - gaitdash-data:/data
    environment:
      GAITDASH_DATA_DIR: /data
      PIP_DISABLE_PIP_VERSION_CHECK: "1"
    command: >
      sh -c "cp -r /app /tmp/src && rm -rf /tmp/src/.venv && python -m venv /opt/venv &&
             /opt/venv/bin/pip install --quiet /tmp/src &&
             /opt/venv/bin/gaitdash demo --out /data/demo-output"
volumes:
  gaitdash-data:
