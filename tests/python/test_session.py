"""The Python module against the CLI: the same image and request give the same answer as
`taihri run --json`, and bad input raises taihri.Error with the library's message.

Run by ctest (tests/CMakeLists.txt) with TAIHRI_LIBRARY, TAIHRI_CLI, TAIHRI_DEMO_DIR set."""

import json
import os
import subprocess
import sys
import unittest

import numpy as np
from PIL import Image

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "python"))
import taihri  # noqa: E402

DEMO = os.environ["TAIHRI_DEMO_DIR"]
CLI = os.environ["TAIHRI_CLI"]
MODEL = os.path.join(DEMO, "taihri-demo-q8.taihri")
CAMERA_TO_BASE = [[0, 0, 1, 0.1], [-1, 0, 0, 0.0], [0, -1, 0, 1.2], [0, 0, 0, 1]]


def frame(index):
    with open(os.path.join(DEMO, "images", f"frame{index}.json")) as f:
        meta = json.load(f)
    path = os.path.join(DEMO, "images", meta["image"])
    return path, np.asarray(Image.open(path).convert("RGB")), meta


def cli_answer(path, meta, *flags):
    out = subprocess.run([CLI, "run", "--model", MODEL, "--image", path, "--fx", str(meta["fx"]),
                          "--fy", str(meta["fy"]), "--cx", str(meta["cx"]), "--cy", str(meta["cy"]),
                          "--threads", "1", *flags], check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def without_run_details(answer):
    return {k: v for k, v in answer.items() if k not in ("image", "timings_ms")}


class SessionTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.session = taihri.Session(MODEL, threads=1)

    @classmethod
    def tearDownClass(cls):
        cls.session.close()

    def test_prompt_matches_the_cli(self):
        path, rgb, meta = frame(0)
        answer = self.session.run(rgb, fx=meta["fx"], fy=meta["fy"], cx=meta["cx"], cy=meta["cy"],
                                  prompt=meta["prompt"])
        self.assertEqual(without_run_details(answer),
                         without_run_details(cli_answer(path, meta, "--prompt", meta["prompt"])))
        self.assertEqual(set(answer["timings_ms"]), {"preprocess", "vision", "prefill", "decode", "total"})
        self.assertEqual(list(answer["confidence"]), list(answer["keypoints_3d"]))
        for name, confidence in answer["confidence"].items():
            if answer["keypoints_3d"][name] is None:
                continue
            self.assertEqual(set(confidence), {"std_px", "std_m", "mass_5", "at_border", "in_frame"})
            self.assertEqual(len(confidence["std_m"]), 3)
            self.assertTrue(0 < confidence["mass_5"] <= 1)

    def test_version_is_the_clis_and_the_answers(self):
        cli = subprocess.run([CLI, "--version"], check=True, capture_output=True, text=True).stdout
        self.assertEqual(cli, f"taihri {taihri.version()}\n")
        self.assertRegex(taihri.version(), r"^\d+\.\d+\.\d+$")
        _, rgb, meta = frame(0)
        answer = self.session.run(rgb, fx=meta["fx"], cx=meta["cx"], cy=meta["cy"], prompt=meta["prompt"])
        self.assertEqual(answer["runtime"]["version"], taihri.version())
        self.assertEqual(answer["runtime"]["model"]["file"], os.path.basename(MODEL))
        self.assertRegex(answer["runtime"]["model"]["content_hash"], r"^[0-9a-f]{16}$")

    def test_task_extrinsics_and_bgr_match_the_cli(self):
        path, rgb, meta = frame(1)
        extrinsics = os.path.join(os.environ.get("TMPDIR", "/tmp"), "python_test_extrinsics.json")
        with open(extrinsics, "w") as f:
            json.dump({"camera_to_base": CAMERA_TO_BASE}, f)
        bgr = np.ascontiguousarray(rgb[:, :, ::-1])
        answer = self.session.run(bgr, colour="bgr", fx=meta["fx"], fy=meta["fy"], cx=meta["cx"], cy=meta["cy"],
                                  task="hand_shake", extrinsics=CAMERA_TO_BASE, bin_decoding="median")
        expected = cli_answer(path, meta, "--task", "hand_shake", "--extrinsics", extrinsics,
                              "--bin-decoding", "median")
        self.assertEqual(without_run_details(answer), without_run_details(expected))
        self.assertIn("keypoints_robot", answer)
        self.assertIn("task", answer)

    def test_keypoint_list_and_padded_rows(self):
        path, rgb, meta = frame(0)
        padded = np.zeros((rgb.shape[0], rgb.shape[1] + 7, 3), np.uint8)
        padded[:, :rgb.shape[1]] = rgb
        view = padded[:, :rgb.shape[1]]
        joints = ["right_shoulder", "right_elbow", "right_wrist"]
        answer = self.session.run(view, fx=meta["fx"], cx=meta["cx"], cy=meta["cy"], fy=meta["fy"], keypoints=joints)
        self.assertEqual(without_run_details(answer),
                         without_run_details(cli_answer(path, meta, "--keypoints", ",".join(joints))))

    def test_errors_carry_the_library_message(self):
        _, rgb, meta = frame(0)
        cases = [
            (dict(fx=0.0, cx=meta["cx"], cy=meta["cy"], prompt="hi"), "f"),
            (dict(fx=meta["fx"], cx=meta["cx"], cy=meta["cy"], keypoints=["right_tail"]), "right_tail"),
            (dict(fx=meta["fx"], cx=meta["cx"], cy=meta["cy"], task="juggling"), "juggling"),
            (dict(fx=meta["fx"], cx=meta["cx"], cy=meta["cy"]), "instruction"),
            (dict(fx=meta["fx"], cx=meta["cx"], cy=meta["cy"], prompt="a", keypoints="right_wrist"), "not both"),
            (dict(fx=meta["fx"], cx=meta["cx"], cy=meta["cy"], task="hug", extrinsics=np.eye(3)), "4x4"),
            (dict(fx=meta["fx"], cx=meta["cx"], cy=meta["cy"], task="hug", extrinsics=np.diag([2.0, 2.0, 2.0, 1.0])), "rotation"),
            (dict(fx=meta["fx"], cx=meta["cx"], cy=meta["cy"], prompt="hi", box="sometimes"), "box"),
            (dict(fx=meta["fx"], cx=meta["cx"], cy=meta["cy"], prompt="hi", crop=-1), "crop"),
        ]
        for kwargs, fragment in cases:
            with self.subTest(kwargs=kwargs):
                with self.assertRaises(taihri.Error) as caught:
                    self.session.run(rgb, **kwargs)
                self.assertIn(fragment, str(caught.exception))
        with self.assertRaises(taihri.Error):
            self.session.run(rgb.astype(np.float32), fx=meta["fx"], cx=meta["cx"], cy=meta["cy"], prompt="hi")
        with self.assertRaises(taihri.Error):
            self.session.run(rgb[:, :, :2], fx=meta["fx"], cx=meta["cx"], cy=meta["cy"], prompt="hi")
        # The session still answers after every failure.
        self.assertIn("keypoints_3d", self.session.run(rgb, fx=meta["fx"], cx=meta["cx"], cy=meta["cy"],
                                                       prompt=meta["prompt"]))

    def test_questions_on_one_frame_answer_as_separate_runs(self):
        _, rgb, meta = frame(0)
        camera = dict(fx=meta["fx"], fy=meta["fy"], cx=meta["cx"], cy=meta["cy"])
        questions = [dict(keypoints=["right_shoulder", "right_elbow", "right_wrist"]),
                     dict(prompt=meta["prompt"]), dict(task="hug")]
        with self.session.encode(rgb, **camera) as encoded:
            for index, question in enumerate(questions):
                asked = self.session.ask(encoded, **question)
                self.assertEqual(asked.pop("question"), index)
                self.assertEqual(asked.pop("frame_reused"), index > 0)
                self.assertEqual(without_run_details(asked), without_run_details(self.session.run(rgb, **camera, **question)))
        with self.assertRaises(taihri.Error):
            self.session.ask(encoded, prompt="hi")
        with self.assertRaises(taihri.Error):
            self.session.ask("not a frame", prompt="hi")

    def test_a_missing_model_names_the_file(self):
        with self.assertRaises(taihri.Error) as caught:
            taihri.Session("/nonexistent/model.taihri")
        self.assertIn("/nonexistent/model.taihri", str(caught.exception))
        self.assertEqual(caught.exception.status, 2)


if __name__ == "__main__":
    unittest.main()
