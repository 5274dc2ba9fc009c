"""Where the arms' 2D error comes from: `taihri run` on the held-out set (tests/data/synthetic-test)
with the left and right arm prompts, split by whether the person faces the camera. For each arm
and each group: the mean 2D error of the joints inside the frame and the share of those answers
that lie nearer the mirror joint (the other arm's) than the asked one.

    /usr/bin/python3 scripts/demo_model/side_swaps.py build/test-models/demo/taihri-demo-q8.taihri [images]

Needs a built `build/bin/taihri` (--taihri sets another). About 0.1 s per request on two cores.
"""
import argparse
import json
import os
import subprocess

import numpy as np

import synth
from train import facing_target

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ARMS = {"left": ("left_shoulder", "left_elbow", "left_wrist"),
        "right": ("right_shoulder", "right_elbow", "right_wrist")}
JOINT_NAMES = list(synth.JOINT_NAMES)


def mirror(name):
    return name.replace("left", "@").replace("right", "left").replace("@", "right")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("model")
    parser.add_argument("images", type=int, nargs="?", default=100)
    parser.add_argument("--taihri", default=os.path.join(REPO, "build", "bin", "taihri"))
    args = parser.parse_args()

    folder = os.path.join(REPO, "tests", "data", "synthetic-test")
    with open(os.path.join(folder, "labels.json")) as f:
        labels = json.load(f)[:args.images]
    # errors[arm][facing] = list of (px error, nearer the mirror joint)
    errors = {arm: {True: [], False: []} for arm in ARMS}
    people = {True: 0, False: 0}
    for label in labels:
        joints3d = np.array(label["joints3d"])
        joints2d = np.array(label["joints2d"])
        faces = facing_target(joints3d)[0] == 1.0
        people[faces] += 1
        for arm, names in ARMS.items():
            answer = json.loads(subprocess.run(
                [args.taihri, "run", "--model", args.model, "--image", os.path.join(folder, label["image"]),
                 "--fx", str(label["fx"]), "--fy", str(label["fy"]), "--cx", str(label["cx"]), "--cy", str(label["cy"]),
                 "--keypoints", ",".join(names)], check=True, capture_output=True, text=True).stdout)
            for name in names:
                u, v = joints2d[JOINT_NAMES.index(name)]
                if not (0 <= u < label["width"] and 0 <= v < label["height"]):
                    continue
                guess = np.array(answer["keypoints_2d"][name])
                other = joints2d[JOINT_NAMES.index(mirror(name))]
                error = float(np.linalg.norm(guess - (u, v)))
                errors[arm][faces].append((error, float(np.linalg.norm(guess - other)) < error))
    print(f"{args.model}, {len(labels)} held-out images: {people[True]} people face the camera, "
          f"{people[False]} are seen from behind")
    print(f"{'arm':6} {'group':12} {'joints':>6} {'mean px':>8} {'nearer the mirror joint':>24}")
    for arm in ARMS:
        for faces in (True, False):
            e = np.array(errors[arm][faces]).reshape(-1, 2)
            if len(e):
                print(f"{arm:6} {'facing' if faces else 'from behind':12} {len(e):6d} {e[:, 0].mean():8.1f} "
                      f"{100 * e[:, 1].mean():23.0f}%")


if __name__ == "__main__":
    main()
