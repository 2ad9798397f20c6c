# One image for every giveway service; the command picks the service:
#   docker run giveway:0.1.0 decider serve      (see deploy/compose.yaml)
# Build from the repository root:  docker build -f deploy/Dockerfile -t giveway:0.1.0 .
FROM python:3.11-slim

ENV PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

# SUMO's and Lanelet2's wheels bundle their libraries; these are the system ones they still load.
RUN apt-get update \
 && apt-get install -y --no-install-recommends libgl1 libglib2.0-0 libxrender1 libxext6 \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /opt/giveway
COPY pyproject.toml README.md ./
COPY giveway ./giveway
COPY schemas ./schemas
COPY services ./services
COPY deploy ./deploy
# Editable: `giveway up` finds deploy/ next to the code, as in a checkout.
RUN pip install -e . \
 && useradd --system --uid 10001 giveway \
 && mkdir -p /var/lib/giveway && chown giveway /var/lib/giveway
COPY deploy/zenoh /etc/giveway/zenoh

ENV GIVEWAY_ZENOH_CONFIG=/etc/giveway/zenoh/client.json5 \
    GIVEWAY_ZENOH_MODE=client
USER giveway
ENTRYPOINT ["giveway"]
CMD ["--help"]
