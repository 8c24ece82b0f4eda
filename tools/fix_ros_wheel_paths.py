"""Point the ROS wheels' exported CMake files at this venv's Python.

The ros-jazzy-* wheels were built under /opt/python/cp311-cp311 and their
exported CMake targets still name that interpreter's include directory and
site-packages. Configuring a rosidl package against them fails until those
strings name this interpreter's paths (DESIGN.md, "Two snags"). Idempotent.
"""
import pathlib
import sys
import sysconfig

BUILDER_PREFIX = "/opt/python/cp311-cp311"
BUILDER_INCLUDE = BUILDER_PREFIX + "/include/python3.11"
BUILDER_SITE = BUILDER_PREFIX + "/lib/python3.11/site-packages"


def main(venv: str) -> int:
    paths = sysconfig.get_paths()
    replacements = {BUILDER_INCLUDE: paths["include"], BUILDER_SITE: paths["purelib"]}
    changed = 0
    for cmake_file in pathlib.Path(venv, "share").rglob("*.cmake"):
        text = cmake_file.read_text(errors="surrogateescape")
        if BUILDER_PREFIX not in text:
            continue
        for old, new in replacements.items():
            text = text.replace(old, new)
        cmake_file.write_text(text, errors="surrogateescape")
        changed += 1
    print(f"fix_ros_wheel_paths: rewrote {changed} CMake file(s) under {venv}/share")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else sys.prefix))
