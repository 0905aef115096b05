# visarm in a container: same pinned versions as the repository (requirements.lock).
FROM python:3.11-slim-bookworm
RUN apt-get update && apt-get install -y --no-install-recommends make libegl1 libgl1 && rm -rf /var/lib/apt/lists/*
WORKDIR /opt/visarm
COPY requirements.lock pyproject.toml README.md ./
RUN pip install --no-cache-dir -r requirements.lock
COPY packages packages
COPY bringup bringup
COPY config config
RUN pip install --no-cache-dir --no-deps -e .
# an editable install compiles nothing: each node process would compile the sources at its start
RUN python -m compileall -q packages bringup
ENV ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
CMD ["visarm", "run", "config/scenarios/default.yaml", "--metrics", "/tmp/metrics.json"]
