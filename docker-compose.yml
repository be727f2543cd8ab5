# gaitdash in a container: migrations, then the server on the built-in simulator.
# The published port is bound to the host's localhost only (patient data: safe by default).
# First account:  docker compose run --rm gaitdash sh -c \
#   'echo "a long password" | /opt/venv/bin/gaitdash users add admin --role admin --password-stdin'
# or open http://localhost:8000/ and give the set-up code from `docker compose logs gaitdash`
# (the browser is another computer to the container).
services:
  gaitdash:
    image: python:3.11-slim
    working_dir: /app
    volumes:
      - ./:/src:ro
      - gaitdash-data:/data
    environment:
      GAITDASH_DATA_DIR: /data
      GAITDASH_DEVICE: simulator
      PIP_DISABLE_PIP_VERSION_CHECK: "1"
    ports:
      - "127.0.0.1:8000:8000"
    # the server and its session processes run at nice -10 (ahead of other programs) so a
    # busy computer delays the sensors and the live display less; without this capability
    # they run at normal priority and say so in the log
    cap_add:
      - SYS_NICE
    # Example serial device (an Xsens or WitMotion receiver, or a microcontroller bridge):
    # devices:
    #   - "/dev/ttyUSB0:/dev/ttyUSB0"
    command: >
      sh -c "rm -rf /app/* && cp -r /src/. /app && rm -rf /app/.venv &&
             python -m venv /opt/venv && /opt/venv/bin/pip install --quiet -e /app &&
             /opt/venv/bin/gaitdash db upgrade &&
             exec /opt/venv/bin/gaitdash serve --host 0.0.0.0 --port 8000"
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/health')"]
      interval: 30s
      timeout: 5s
      retries: 3
    restart: unless-stopped
volumes:
  gaitdash-data:
