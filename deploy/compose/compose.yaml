# Broker + ground station with Docker Compose (Linux hosts; host networking, so the ports and
# listen addresses are those of ground.toml and mosquitto.conf). First, on the host:
#   linewalk ground init /srv/linewalk --robot r1 --broker-bind 0.0.0.0 --host station.example
#   echo 'a-long-password' | linewalk ground user add --config /srv/linewalk/ground.toml --user op --role admin
# then, from this folder (LINEWALK_UID, not UID: bash's UID is read-only):
#   LINEWALK_STATION=/srv/linewalk LINEWALK_UID=$(id -u) LINEWALK_GID=$(id -g) docker compose up -d
# The station folder is mounted at the same path inside both containers (mosquitto.conf and
# ground.toml name absolute paths there); both run as the folder's owner. Nothing secret is in
# the images. See docs/ground-station.md ("compose").
services:
  broker:
    image: eclipse-mosquitto:2
    command: ["mosquitto", "-c", "${LINEWALK_STATION:?set LINEWALK_STATION}/broker/mosquitto.conf"]
    user: "${LINEWALK_UID:?set LINEWALK_UID}:${LINEWALK_GID:?set LINEWALK_GID}"
    network_mode: host
    volumes:
      - "${LINEWALK_STATION}:${LINEWALK_STATION}"
    restart: unless-stopped

  ground:
    build:
      context: ../..
      dockerfile: deploy/compose/Dockerfile
    command: ["linewalk", "ground", "serve", "--config", "${LINEWALK_STATION}/ground.toml"]
    user: "${LINEWALK_UID}:${LINEWALK_GID}"
    network_mode: host
    volumes:
      - "${LINEWALK_STATION}:${LINEWALK_STATION}"
    depends_on:
      - broker
    stop_grace_period: 20s
    restart: unless-stopped
