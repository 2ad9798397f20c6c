# GENERATED from deploy/placement/three-computers.yaml by
#   giveway up --placement deploy/placement/three-computers.yaml \
#     --print-compose > deploy/compose.yaml
# Do not edit: tests/unit/test_deploy_compose.py fails when it and the placement differ.
# Project name: giveway-ego (COMPOSE_PROJECT_NAME in deploy/.env, or -p giveway-ego).
# Images: deploy/Dockerfile; base image GIVEWAY_BASE_IMAGE (default python:3.11-slim).
services:
  router-sensing:
    image: giveway:0.1.0
    build:
      context: ..
      dockerfile: deploy/Dockerfile
      target: runtime
      args:
        BASE: ${GIVEWAY_BASE_IMAGE:-python:3.11-slim}
    command:
    - router
    - --zenoh
    - /etc/giveway/zenoh/router.json5
    - --listen
    - tcp/10.77.0.11:7447
    - --connect
    - tcp/10.77.0.12:7447
    - --connect
    - tcp/10.77.0.13:7447
    volumes:
    - ./zenoh:/etc/giveway/zenoh:ro
    restart: unless-stopped
    networks:
      vehicle:
        ipv4_address: 10.77.0.11
    healthcheck:
      test:
      - CMD
      - python
      - -c
      - import socket; socket.create_connection(('10.77.0.11', 7447), 2).close()
      interval: 5s
      timeout: 15s
      retries: 3
      start_period: 180s
  scenario:
    image: giveway-sim:0.1.0
    build:
      context: ..
      dockerfile: deploy/Dockerfile
      target: sim
      args:
        BASE: ${GIVEWAY_BASE_IMAGE:-python:3.11-slim}
    command:
    - up
    - --prepare-scenario
    - /var/lib/giveway/scenario
    - --scenario
    - roundabout
    - --seed
    - '1'
    volumes:
    - scenario:/var/lib/giveway
    restart: 'no'
    network_mode: none
  map:
    image: giveway:0.1.0
    build:
      context: ..
      dockerfile: deploy/Dockerfile
      target: runtime
      args:
        BASE: ${GIVEWAY_BASE_IMAGE:-python:3.11-slim}
    command:
    - map
    - serve
    - /var/lib/giveway/scenario/map.net.xml
    environment:
      GIVEWAY_VEHICLE: ego
      GIVEWAY_ZENOH_MODE: client
      GIVEWAY_ZENOH_CONNECT: tcp/10.77.0.11:7447
      GIVEWAY_ZENOH_CONFIG: /etc/giveway/zenoh/client.json5
    volumes:
    - ./zenoh:/etc/giveway/zenoh:ro
    - scenario:/var/lib/giveway
    depends_on:
      router-sensing:
        condition: service_started
      scenario:
        condition: service_completed_successfully
    networks:
      vehicle:
        ipv4_address: 10.77.0.254
    restart: unless-stopped
    healthcheck:
      test:
      - CMD
      - python
      - -m
      - giveway.launcher.health
      - --check
      - map
      interval: 5s
      timeout: 15s
      retries: 3
      start_period: 180s
  prediction:
    image: giveway:0.1.0
    build:
      context: ..
      dockerfile: deploy/Dockerfile
      target: runtime
      args:
        BASE: ${GIVEWAY_BASE_IMAGE:-python:3.11-slim}
    command:
    - prediction
    - serve
    environment:
      GIVEWAY_VEHICLE: ego
      GIVEWAY_ZENOH_MODE: client
      GIVEWAY_ZENOH_CONNECT: tcp/10.77.0.11:7447
      GIVEWAY_ZENOH_CONFIG: /etc/giveway/zenoh/client.json5
    volumes:
    - ./zenoh:/etc/giveway/zenoh:ro
    - scenario:/var/lib/giveway
    depends_on:
      router-sensing:
        condition: service_started
    networks:
      vehicle:
        ipv4_address: 10.77.0.253
    restart: unless-stopped
    healthcheck:
      test:
      - CMD
      - python
      - -m
      - giveway.launcher.health
      - --check
      - prediction
      interval: 5s
      timeout: 15s
      retries: 3
      start_period: 180s
  router-planning:
    image: giveway:0.1.0
    build:
      context: ..
      dockerfile: deploy/Dockerfile
      target: runtime
      args:
        BASE: ${GIVEWAY_BASE_IMAGE:-python:3.11-slim}
    command:
    - router
    - --zenoh
    - /etc/giveway/zenoh/router.json5
    - --listen
    - tcp/10.77.0.12:7447
    - --connect
    - tcp/10.77.0.11:7447
    - --connect
    - tcp/10.77.0.13:7447
    volumes:
    - ./zenoh:/etc/giveway/zenoh:ro
    restart: unless-stopped
    networks:
      vehicle:
        ipv4_address: 10.77.0.12
    healthcheck:
      test:
      - CMD
      - python
      - -c
      - import socket; socket.create_connection(('10.77.0.12', 7447), 2).close()
      interval: 5s
      timeout: 15s
      retries: 3
      start_period: 180s
  decider:
    image: giveway:0.1.0
    build:
      context: ..
      dockerfile: deploy/Dockerfile
      target: runtime
      args:
        BASE: ${GIVEWAY_BASE_IMAGE:-python:3.11-slim}
    command:
    - decider
    - serve
    environment:
      GIVEWAY_VEHICLE: ego
      GIVEWAY_ZENOH_MODE: client
      GIVEWAY_ZENOH_CONNECT: tcp/10.77.0.12:7447
      GIVEWAY_ZENOH_CONFIG: /etc/giveway/zenoh/client.json5
    volumes:
    - ./zenoh:/etc/giveway/zenoh:ro
    - scenario:/var/lib/giveway
    depends_on:
      router-planning:
        condition: service_started
    networks:
      vehicle:
        ipv4_address: 10.77.0.252
    restart: unless-stopped
    healthcheck:
      test:
      - CMD
      - python
      - -m
      - giveway.launcher.health
      - --check
      - yield_decider
      interval: 5s
      timeout: 15s
      retries: 3
      start_period: 180s
  router-control:
    image: giveway:0.1.0
    build:
      context: ..
      dockerfile: deploy/Dockerfile
      target: runtime
      args:
        BASE: ${GIVEWAY_BASE_IMAGE:-python:3.11-slim}
    command:
    - router
    - --zenoh
    - /etc/giveway/zenoh/router.json5
    - --listen
    - tcp/10.77.0.13:7447
    - --connect
    - tcp/10.77.0.11:7447
    - --connect
    - tcp/10.77.0.12:7447
    volumes:
    - ./zenoh:/etc/giveway/zenoh:ro
    restart: unless-stopped
    networks:
      vehicle:
        ipv4_address: 10.77.0.13
    healthcheck:
      test:
      - CMD
      - python
      - -c
      - import socket; socket.create_connection(('10.77.0.13', 7447), 2).close()
      interval: 5s
      timeout: 15s
      retries: 3
      start_period: 180s
  fsm:
    image: giveway:0.1.0
    build:
      context: ..
      dockerfile: deploy/Dockerfile
      target: runtime
      args:
        BASE: ${GIVEWAY_BASE_IMAGE:-python:3.11-slim}
    command:
    - fsm
    - serve
    environment:
      GIVEWAY_VEHICLE: ego
      GIVEWAY_ZENOH_MODE: client
      GIVEWAY_ZENOH_CONNECT: tcp/10.77.0.13:7447
      GIVEWAY_ZENOH_CONFIG: /etc/giveway/zenoh/client.json5
    volumes:
    - ./zenoh:/etc/giveway/zenoh:ro
    - scenario:/var/lib/giveway
    depends_on:
      router-control:
        condition: service_started
    networks:
      vehicle:
        ipv4_address: 10.77.0.251
    restart: unless-stopped
    healthcheck:
      test:
      - CMD
      - python
      - -m
      - giveway.launcher.health
      - --check
      - fsm
      interval: 5s
      timeout: 15s
      retries: 3
      start_period: 180s
  bridge:
    image: giveway-sim:0.1.0
    build:
      context: ..
      dockerfile: deploy/Dockerfile
      target: sim
      args:
        BASE: ${GIVEWAY_BASE_IMAGE:-python:3.11-slim}
    command:
    - bridge
    - --scenario
    - roundabout
    - --episode
    - '0'
    - --seed
    - '1'
    - --clock
    - lockstep
    - --json
    - /var/lib/giveway/scenario/verdict.json
    environment:
      GIVEWAY_VEHICLE: ego
      GIVEWAY_ZENOH_MODE: client
      GIVEWAY_ZENOH_CONNECT: tcp/10.77.0.13:7447
      GIVEWAY_ZENOH_CONFIG: /etc/giveway/zenoh/client.json5
    volumes:
    - ./zenoh:/etc/giveway/zenoh:ro
    - scenario:/var/lib/giveway
    depends_on:
      router-control:
        condition: service_started
      scenario:
        condition: service_completed_successfully
      map:
        condition: service_healthy
      prediction:
        condition: service_healthy
      decider:
        condition: service_healthy
      fsm:
        condition: service_healthy
    networks:
      vehicle:
        ipv4_address: 10.77.0.250
    restart: 'no'
volumes:
  scenario: {}
networks:
  vehicle:
    driver: bridge
    ipam:
      config:
      - subnet: 10.77.0.0/24
