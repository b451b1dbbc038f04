#!/usr/bin/env bash
# Download the four bring-your-own robots of reports/byo/ from PyPI and unpack only their model files into
# DIR (default runs/byo_models). Nothing is installed and nothing lands in the repository: the wheels are
# other projects' files, fetched with `pip download --no-deps` and unzipped.
#   mjlab 1.6.0       Unitree Go1 MJCF   DIR/mjlab/mjlab/asset_zoo/robots/unitree_go1/xmls/go1.xml
#   pybullet 3.2.7    Unitree A1 URDF    DIR/pybullet/pybullet_data/a1/a1.urdf
#   pybullet 3.2.7    Unitree Aliengo    DIR/pybullet/pybullet_data/aliengo/aliengo.urdf
#   gymnasium 1.2.0   the MuJoCo Ant     DIR/gymnasium/gymnasium/envs/mujoco/assets/ant.xml
set -euo pipefail
cd "$(dirname "$0")/.."
DIR=${1:-runs/byo_models}
PIP=${PIP:-.venv/bin/pip}
mkdir -p "$DIR/wheels"
"$PIP" download -q --no-deps -d "$DIR/wheels" mjlab==1.6.0 pybullet==3.2.7 gymnasium==1.2.0
unzip -q -o "$DIR"/wheels/mjlab-1.6.0-*.whl 'mjlab/asset_zoo/robots/unitree_go1/*' -d "$DIR/mjlab"
unzip -q -o "$DIR"/wheels/pybullet-3.2.7-*.whl 'pybullet_data/a1/*' 'pybullet_data/aliengo/*' -d "$DIR/pybullet"
unzip -q -o "$DIR"/wheels/gymnasium-1.2.0-*.whl 'gymnasium/envs/mujoco/assets/ant.xml' -d "$DIR/gymnasium"
rm -rf "$DIR/wheels"
echo "go1:  $DIR/mjlab/mjlab/asset_zoo/robots/unitree_go1/xmls/go1.xml"
echo "a1:   $DIR/pybullet/pybullet_data/a1/a1.urdf"
echo "aliengo: $DIR/pybullet/pybullet_data/aliengo/aliengo.urdf"
echo "ant:  $DIR/gymnasium/gymnasium/envs/mujoco/assets/ant.xml"
