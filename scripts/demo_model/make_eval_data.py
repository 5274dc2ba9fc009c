"""Writes the data the repository ships with the demo model:

- tests/data/synthetic-test/: the held-out test split (200 focal-unified images, labels.json in
  synth.py's format) and baseline.json, the training set's mean pose that the C++ test
  (tests/demo/demo_model_test.cpp) must beat twice over;
- apps/demo/images/: a few native-resolution camera frames (focal 400-1400 px) with their
  intrinsics, a prompt and the ground truth each, for the README's first command.

    /usr/bin/python3 scripts/demo_model/make_eval_data.py --repo .
"""
import argparse
import json
import os

import numpy as np
from PIL import Image

import synth
from train import UNIFIED_FOCAL

TEST_IMAGES = 200
BASELINE_SAMPLES = 4000

# (test-split index, prompt): picked for a visible person doing the prompt's task.
DEMO_PROMPTS = [
    "Shake my right hand.",
    "Can you provide the 2D and 3D coordinates of the following keypoints of the person: "
    "left_shoulder, left_elbow, left_wrist?",
    "Massage my shoulders.",
    "Can you provide the 2D and 3D coordinates of the following keypoints of the person: "
    "left_hip, right_hip, left_knee, right_knee?",
]


def write_test_split(out_dir, seed):
    os.makedirs(out_dir, exist_ok=True)
    labels = []
    for i in range(TEST_IMAGES):
        s = synth.make_sample(seed, "test", i, unified_focal=UNIFIED_FOCAL)
        name = f"{i:06d}.png"
        Image.fromarray(s.image).save(os.path.join(out_dir, name), compress_level=9)
        labels.append(synth.sample_label(s, name))
    with open(os.path.join(out_dir, "labels.json"), "w") as f:
        json.dump(labels, f)


def write_baseline(out_dir, seed):
    """The training split's mean camera-frame pose (so at the mean depth) and mean 2D position
    as a fraction of the image: what a model that ignores the image would answer."""
    xyz, uv = [], []
    for i in range(BASELINE_SAMPLES):
        s = synth.make_sample(seed, "train", i, unified_focal=UNIFIED_FOCAL)
        height, width = s.image.shape[:2]
        xyz.append(s.joints3d)
        uv.append(s.joints2d / np.array([width, height]))
    baseline = {"samples": BASELINE_SAMPLES, "split": "train", "seed": seed,
                "mean_joints3d": np.round(np.mean(xyz, axis=0), 5).tolist(),
                "mean_joints2d_fraction": np.round(np.mean(uv, axis=0), 5).tolist()}
    with open(os.path.join(out_dir, "baseline.json"), "w") as f:
        json.dump(baseline, f, indent=1)


def write_demo_images(out_dir, repo, seed):
    """Native frames of the demo split with the shoulders and arms in view; frameK.json holds the
    camera and prompt, ground_truth.jsonl the joints in `taihri eval`'s format (image paths as
    scripts/demo.sh passes them, relative to the repository)."""
    os.makedirs(out_dir, exist_ok=True)
    arms = [16, 17, 18, 19, 20, 21]
    index = 0
    truth = []
    for k, prompt in enumerate(DEMO_PROMPTS):
        while True:
            s = synth.make_sample(seed, "demo", index, native=True)
            index += 1
            if s.visible[arms].all() and s.pose in ("handshake", "standing", "reaching", "waving"):
                break
        name = f"frame{k}.png"
        Image.fromarray(s.image).save(os.path.join(out_dir, name), compress_level=9)
        camera = {"image": name, "fx": round(s.fx, 3), "fy": round(s.fy, 3), "cx": round(s.cx, 3),
                  "cy": round(s.cy, 3), "prompt": prompt}
        with open(os.path.join(out_dir, f"frame{k}.json"), "w") as f:
            json.dump(camera, f, indent=1)
        path = os.path.relpath(os.path.join(out_dir, name), repo)
        truth.append({"image": path,
                      "joints_3d": {n: np.round(s.joints3d[j], 5).tolist() for j, n in enumerate(synth.JOINT_NAMES)},
                      "joints_2d": {n: np.round(s.joints2d[j], 2).tolist() for j, n in enumerate(synth.JOINT_NAMES)}})
    with open(os.path.join(out_dir, "ground_truth.jsonl"), "w") as f:
        f.writelines(json.dumps(t) + "\n" for t in truth)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repo", required=True, help="the taihri.cpp checkout")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    test_dir = os.path.join(args.repo, "tests", "data", "synthetic-test")
    write_test_split(test_dir, args.seed)
    write_baseline(test_dir, args.seed)
    write_demo_images(os.path.join(args.repo, "apps", "demo", "images"), args.repo, args.seed)


if __name__ == "__main__":
    main()
