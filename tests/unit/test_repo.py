"""Repository contracts: pinned install, Docker uses the same lock, CI calls make test."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_lock_file_pins_every_dependency():
    lines = [
        line
        for line in (ROOT / "requirements.lock").read_text().splitlines()
        if line and not line.startswith("#")
    ]
    assert all("==" in line for line in lines)
    names = {line.split("==")[0].lower() for line in lines}
    for dep in (
        "ros-jazzy-rclpy",
        "ros-jazzy-common-interfaces",
        "ros-jazzy-rmw-fastrtps-cpp",
        "pybullet",
        "opencv-python-headless",
        "pin",
        "scipy",
        "mcap",
        "mcap-ros2-support",
        "rosbags",
        "pytest",
        "ruff",
    ):
        assert dep in names, dep


def test_dockerfile_installs_from_the_lock_file():
    text = (ROOT / "docker" / "Dockerfile").read_text()
    assert (
        "COPY requirements.lock" in text
        and "pip install --no-cache-dir -r requirements.lock" in text
    )
    assert "visarm" in text and "run" in text


def test_ci_calls_make_test():
    assert "make test" in (ROOT / ".ci" / "run").read_text()


def test_readme_topic_table_is_current():
    from visarm_ros.topics import markdown_table

    assert markdown_table() in (ROOT / "README.md").read_text()
