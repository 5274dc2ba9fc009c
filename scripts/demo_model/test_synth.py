"""Tests of synth.py. Run: /usr/bin/python3 -m unittest scripts/demo_model/test_synth.py"""
import json
import os
import subprocess
import sys
import tempfile
import unittest

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import synth  # noqa: E402

U = 200.0


def _project(sample):
    j = sample.joints3d
    return np.stack([sample.fx * j[:, 0] / j[:, 2] + sample.cx, sample.fy * j[:, 1] / j[:, 2] + sample.cy], 1)


def _inside_and_in_front(sample):
    h, w = sample.image.shape[:2]
    u, v = sample.joints2d.T
    return (u >= 0) & (u < w) & (v >= 0) & (v < h) & (sample.joints3d[:, 2] > synth.VISIBLE_MIN_Z)


class SynthTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.samples = [synth.make_sample(3, "train", i, unified_focal=U) for i in range(60)]

    def test_joint_names_follow_smpl_order(self):
        self.assertEqual(len(synth.JOINT_NAMES), 22)
        self.assertEqual(synth.JOINT_NAMES[:3], ["pelvis", "left_hip", "right_hip"])
        self.assertEqual(synth.JOINT_NAMES[15], "head")
        self.assertEqual(synth.JOINT_NAMES[20:], ["left_wrist", "right_wrist"])

    def test_sample_is_a_pure_function_of_seed_split_index(self):
        a = synth.make_sample(7, "val", 11, unified_focal=U)
        b = synth.make_sample(7, "val", 11, unified_focal=U)
        np.testing.assert_array_equal(a.image, b.image)
        np.testing.assert_array_equal(a.joints3d, b.joints3d)
        others = [synth.make_sample(7, split, 11, unified_focal=U) for split in ("train", "test")]
        others.append(synth.make_sample(8, "val", 11, unified_focal=U))
        others.append(synth.make_sample(7, "val", 12, unified_focal=U))
        for other in others:
            self.assertFalse(np.allclose(a.joints3d, other.joints3d))

    def test_labels_are_pinhole_projections(self):
        native = [synth.make_sample(3, "train", i, native=True) for i in range(3)]
        for s in self.samples + native:
            self.assertEqual(s.image.dtype, np.uint8)
            self.assertEqual(s.image.ndim, 3)
            self.assertEqual(s.image.shape[2], 3)
            self.assertEqual(s.fx, s.fy)
            np.testing.assert_allclose(s.joints2d, _project(s), atol=1e-6)
        for s in self.samples:
            self.assertEqual(s.fx, U)

    def test_unified_image_is_the_focal_unified_native_scene(self):
        for i in range(4):
            native = synth.make_sample(5, "test", i)
            small = synth.make_sample(5, "test", i, unified_focal=U)
            h, w = native.image.shape[:2]
            self.assertTrue(400 <= native.fx <= 1400)
            self.assertTrue(0.74 <= w / native.fx <= 1.16)
            np.testing.assert_array_equal(native.joints3d, small.joints3d)
            self.assertEqual(native.pose, small.pose)
            self.assertEqual(small.image.shape[:2], (int(h * U / native.fx), int(w * U / native.fx)))
            self.assertAlmostEqual(small.cx, native.cx * small.image.shape[1] / w)
            self.assertAlmostEqual(small.cy, native.cy * small.image.shape[0] / h)
            # Same scene: the small image looks like the downscaled native one.
            shrunk = synth.cv2.resize(native.image, small.image.shape[1::-1],
                                      interpolation=synth.cv2.INTER_AREA)
            self.assertLess(np.abs(shrunk.astype(float) - small.image).mean(), 6)

    def test_bone_lengths_do_not_depend_on_pose(self):
        rng = np.random.default_rng(1)
        person = synth.sample_person(rng)
        self.assertTrue(1.5 <= person.height <= 1.95)
        rest = np.linalg.norm(person.offsets, axis=1)
        for family in synth.POSE_FAMILIES:
            for _ in range(5):
                positions, _ = synth.forward_kinematics(person.offsets, synth.sample_pose(rng, family))
                lengths = [np.linalg.norm(positions[j] - positions[p])
                           for j, p in enumerate(synth.PARENTS) if p >= 0]
                np.testing.assert_allclose(lengths, rest[1:], atol=1e-12)

    def test_poses_respect_joint_limits(self):
        rng = np.random.default_rng(2)
        limits = synth.joint_limits()
        for family in synth.POSE_FAMILIES:
            for _ in range(20):
                angles = synth.sample_pose(rng, family)
                self.assertTrue((angles >= limits[..., 0] - 1e-9).all())
                self.assertTrue((angles <= limits[..., 1] + 1e-9).all())

    def test_joints_lie_in_the_interaction_volume(self):
        inside = [(np.abs(s.joints3d[:, :2]) <= synth.VOLUME_XY).all() and (s.joints3d[:, 2] >= 0).all()
                  and (s.joints3d[:, 2] <= synth.VOLUME_Z).all() for s in self.samples]
        self.assertGreaterEqual(np.mean(inside), 0.98)
        depths = [s.joints3d[0, 2] for s in self.samples]
        self.assertLess(min(depths), 1.0)
        self.assertGreater(max(depths), 2.0)

    def test_visibility_means_in_frame_in_front_and_not_occluded(self):
        occluded = 0
        for s in self.samples:
            possible = _inside_and_in_front(s)
            self.assertFalse((s.visible & ~possible).any())
            occluded += (possible & ~s.visible).any()
            self.assertGreater(s.visible.sum(), 0)
        self.assertGreater(occluded, 0)  # occluders do hide joints in some samples
        self.assertLess(occluded, len(self.samples) // 2)

    def test_left_joints_are_the_persons_left(self):
        checked = 0
        for s in self.samples:
            j = s.joints3d
            left, up = j[1] - j[2], j[12] - j[0]  # hips; pelvis to neck
            forward = np.cross(left, up)
            facing = forward @ -j[0] / np.linalg.norm(forward) / np.linalg.norm(j[0])
            if abs(facing) > 0.6 and (j[[1, 2], 2] > 0.1).all():
                # Facing the camera, the person's left hip appears on the image's right.
                self.assertEqual(s.joints2d[1, 0] > s.joints2d[2, 0], facing > 0)
                checked += 1
        self.assertGreater(checked, 10)

    def test_geometry_behind_the_camera_is_clipped(self):
        rng, noise_rng = synth._rngs(0, "train", 0)
        person = synth.sample_person(rng)
        positions, rotations = synth.forward_kinematics(person.offsets, synth.sample_pose(rng, "reaching"))
        floor = synth._vertical_extent(person, positions, rotations)[0]
        camera, rotation, _ = synth._place_person(rng, positions, floor)
        translation = -rotation @ positions[synth._J["spine3"]]  # the camera inside the chest
        scene = synth._sample_scene(rng, camera, positions @ rotation.T + translation + (0, 0, 1))
        ends = synth.part_endpoints(person, positions, rotations) @ rotation.T + translation
        self.assertTrue((ends[..., 2] < 0).any() and (ends[..., 2] > 0).any())
        view = synth._View(U, 100.0, 75.0, 200, 150, synth.SUPERSAMPLE)
        image = synth._render(view, scene, person, ends, noise_rng)
        self.assertEqual(image.shape, (150, 200, 3))

    def test_cli_writes_images_labels_and_preview(self):
        with tempfile.TemporaryDirectory() as out:
            script = os.path.join(os.path.dirname(os.path.abspath(__file__)), "synth.py")
            subprocess.run([sys.executable, script, "--out", out, "--split", "test", "--count", "3",
                            "--seed", "0", "--unified-focal", "200", "--preview", "2"],
                           check=True, capture_output=True)
            with open(os.path.join(out, "labels.json")) as f:
                labels = json.load(f)
            self.assertEqual([label["image"] for label in labels], ["000000.png", "000001.png", "000002.png"])
            self.assertTrue(os.path.exists(os.path.join(out, "preview.png")))
            sample = synth.make_sample(0, "test", 1, unified_focal=200)
            label = labels[1]
            self.assertEqual((label["height"], label["width"]), sample.image.shape[:2])
            np.testing.assert_allclose(label["joints2d"], sample.joints2d, atol=5e-5)
            np.testing.assert_allclose(label["joints3d"], sample.joints3d, atol=5e-6)
            self.assertEqual(label["visible"], sample.visible.tolist())
            image = np.asarray(synth.Image.open(os.path.join(out, "000001.png")))
            np.testing.assert_array_equal(image, sample.image)


if __name__ == "__main__":
    unittest.main()
