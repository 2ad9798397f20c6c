# The giveway images; the command picks the service (see deploy/compose.yaml):
#   docker run giveway:0.1.0 decider serve
# Two targets, built from the repository root:
#   runtime  the four services and the Zenoh router (`giveway router`), without SUMO
#            docker build -f deploy/Dockerfile --target runtime -t giveway:0.1.0 .
#   sim      with SUMO, for the scenario job and the bridge (the default target)
#            docker build -f deploy/Dockerfile --target sim -t giveway-sim:0.1.0 .
# BASE: python:3.11-slim, or any Debian bookworm image (deploy/offline-image.sh makes one
# without a registry: --build-arg BASE=giveway-base:bookworm). Python packages come from
# deploy/wheels/ without an index when it holds wheels, from the index otherwise; the
# wheels stay in a build stage, never in an image.
ARG BASE=python:3.11-slim

FROM ${BASE} AS base
ENV PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    LANG=C.UTF-8 \
    VIRTUAL_ENV=/opt/venv \
    PATH=/opt/venv/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
    MPLCONFIGDIR=/tmp/matplotlib \
    GIVEWAY_ZENOH_CONFIG=/etc/giveway/zenoh/client.json5 \
    GIVEWAY_ZENOH_MODE=client
COPY deploy/image-install.sh /usr/local/sbin/giveway-image-install
# A Debian base has python3 without venv and no `python` command: the venv gives both
# (and pip may install into it: the system interpreter is externally managed).
RUN giveway-image-install python \
 && useradd --system --uid 10001 giveway \
 && mkdir -p /var/lib/giveway && chown giveway /var/lib/giveway

FROM base AS venv
COPY deploy/wheels/ /tmp/wheels/
COPY pyproject.toml /tmp/pyproject.toml
RUN giveway-image-install venv && giveway-image-install deps

# The project itself, editable: `giveway up` finds deploy/ next to the code, as in a checkout.
FROM base AS source
WORKDIR /opt/giveway
COPY pyproject.toml README.md ./
COPY giveway ./giveway
COPY schemas ./schemas
COPY services ./services
COPY deploy/placement ./deploy/placement
COPY deploy/zenoh ./deploy/zenoh

FROM base AS runtime
COPY --from=venv /opt/venv /opt/venv
COPY --from=source /opt/giveway /opt/giveway
WORKDIR /opt/giveway
RUN pip install --no-deps --no-build-isolation --no-index -e . \
 && mkdir -p /etc/giveway && cp -r deploy/zenoh /etc/giveway/zenoh
USER giveway
ENTRYPOINT ["giveway"]
CMD ["--help"]

# The classic builder runs every stage above its target: the sim stages come last.
# What SUMO's wheels (netconvert, libsumo) load from the system.
FROM base AS sim-base
ARG SIM_PACKAGES="libatomic1 libgl1 libx11-6 libxext6 libxrender1"
RUN giveway-image-install apt ${SIM_PACKAGES}

FROM venv AS venv-sim
RUN giveway-image-install deps sim

FROM sim-base AS sim
COPY --from=venv-sim /opt/venv /opt/venv
COPY --from=source /opt/giveway /opt/giveway
WORKDIR /opt/giveway
RUN pip install --no-deps --no-build-isolation --no-index -e . \
 && mkdir -p /etc/giveway && cp -r deploy/zenoh /etc/giveway/zenoh
USER giveway
ENTRYPOINT ["giveway"]
CMD ["--help"]
