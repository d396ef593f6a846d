#!/usr/bin/env bash
# Gradescope runs this once, as root, when it builds the autograder image (the bundle is unpacked in
# /autograder/source): Python, mmtrack's wheel with exactly the versions of the project's lock, and the
# Panda's mesh cache. AUTOGRADER (default /autograder) lets it run elsewhere; AUTOGRADER_PYTHON (default
# python3) names the interpreter; AUTOGRADER_APT=0 skips apt (an image that already has Python and the
# libraries below). pip reads its usual settings, so PIP_NO_INDEX=1 PIP_FIND_LINKS=DIR (or PIP_INDEX_URL)
# installs from a wheelhouse or an index of the instructor's, offline.
set -euo pipefail
root="${AUTOGRADER:-/autograder}"
python="${AUTOGRADER_PYTHON:-python3}"
if [ "${AUTOGRADER_APT:-1}" != 0 ]; then
    apt-get update
    # venv, and the runtime libraries Drake's wheels need (https://drake.mit.edu/pip.html)
    apt-get install -y --no-install-recommends python3 python3-venv libx11-6 libsm6 libglib2.0-0
fi
version=$("$python" -c 'import sys; print("%d.%d" % sys.version_info[:2])')
# The exact versions the project's CI tested on this Python, and nothing else: every package of the lock
# without resolving (--no-deps), then the wheel, then pip check that the wheel's requirements hold.
lock="$root/source/requirements/py$version.txt"
if [ ! -f "$lock" ]; then
    echo "setup.sh: no lock for Python $version ($lock): use a base image whose Python has one of:" \
        "$(cd "$root/source/requirements" && echo py*.txt)" >&2
    exit 1
fi
wheels=("$root"/source/wheels/mmtrack_drake-*.whl)
"$python" -m venv "$root/venv"
pip=("$root/venv/bin/python" -m pip install --no-deps --no-input)
"${pip[@]}" --requirement "$lock"
"${pip[@]}" "${wheels[0]}"
"$root/venv/bin/python" -m pip check
"$root/venv/bin/python" -m mmtrack.model.arms --prepare
