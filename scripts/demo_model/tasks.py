"""TAIHRI training examples from synthetic samples: the prompt (keypoint list or free instruction),
the answer in the runtime grammar's canonical spelling (docs/grammar.md) and the token ids of
the whole chat, exactly as the C++ session builds them (runtime/session.cpp, tokenizer/chat_template.cpp).
"""
from dataclasses import dataclass

import numpy as np

from build_tokenizer import ByteTokenizer
from synth import JOINT_NAMES

PROMPT_HEAD = "Can you provide the 2D and 3D coordinates of the following keypoints of the person: "
NUM_BINS = 1000

# spec/taihri.md §7 body-part configurations (SMPL joint ids).
EVAL_CONFIGS = {
    "upper": [16, 17, 18, 19],
    "lower": [1, 2, 4, 5],
    "l_upper": [16, 18, 20],
    "r_upper": [17, 19, 21],
}

J = {name: i for i, name in enumerate(JOINT_NAMES)}

# Free instructions: the model itself picks the task-relevant joints (spec/taihri.md §3).
INSTRUCTIONS = [
    ("Shake my right hand.", ["right_wrist"]),
    ("Shake my left hand.", ["left_wrist"]),
    ("shake my right hand", ["right_wrist"]),
    ("Give the person a big hug.", ["left_shoulder", "right_shoulder"]),
    ("Massage my shoulders.", ["left_shoulder", "right_shoulder"]),
    ("assist the person to stand from left", ["left_shoulder", "left_elbow", "left_wrist"]),
    ("assist the person to stand from right", ["right_shoulder", "right_elbow", "right_wrist"]),
    ("Take the cup from my right hand.", ["right_wrist"]),
    ("Take the cup from my left hand.", ["left_wrist"]),
    ("Where is my head?", ["head"]),
    ("Help me tie my shoes.", ["left_foot", "right_foot"]),
    ("Check my knees.", ["left_knee", "right_knee"]),
    ("Where are my hips?", ["left_hip", "right_hip"]),
    ("Put the blanket over my legs.", ["left_knee", "right_knee", "left_ankle", "right_ankle"]),
    ("Track my left arm.", ["left_shoulder", "left_elbow", "left_wrist"]),
    ("Track my right arm.", ["right_shoulder", "right_elbow", "right_wrist"]),
    ("Find my upper body.", ["left_shoulder", "right_shoulder", "left_elbow", "right_elbow"]),
    ("Give me a high five.", ["right_wrist"]),
    ("Hold my hands.", ["left_wrist", "right_wrist"]),
    ("Support my back.", ["spine1", "spine2", "spine3"]),
]


@dataclass
class Example:
    prompt: str
    joints: list          # SMPL ids the answer lists, in order
    answer: str


def bin_of(value, lo, hi):
    """spec/taihri.md §5 inverted: value = N / 999 * (hi - lo) + lo, N clipped to 0..999."""
    n = int(round((value - lo) / (hi - lo) * (NUM_BINS - 1)))
    return min(max(n, 0), NUM_BINS - 1)


def answer_text(joints, uv, xyz, width, height, volume):
    """Canonical answer: one space between items, ", " between bins, no box."""
    names = [JOINT_NAMES[j] for j in joints]
    two_d = "".join(f" <|{n}|> <{bin_of(uv[j, 0], 0, width)}>, <{bin_of(uv[j, 1], 0, height)}>"
                    for n, j in zip(names, joints))
    (x0, x1), (y0, y1), (z0, z1) = volume
    three_d = "".join(f" <|{n}|> <{bin_of(xyz[j, 0], x0, x1)}>, <{bin_of(xyz[j, 1], y0, y1)}>, "
                      f"<{bin_of(xyz[j, 2], z0, z1)}>" for n, j in zip(names, joints))
    return f"<|kpt2d_start|>{two_d} <|kpt2d_end|> <|kpt3d_start|>{three_d} <|kpt3d_end|><|im_end|>"


def keypoint_prompt(joints):
    return PROMPT_HEAD + ", ".join(JOINT_NAMES[j] for j in joints) + "?"


def sample_request(rng):
    """(prompt, joints): list prompts for the evaluation configurations and random subsets, free
    instructions from the bank above and a generic 'tell me X and Y' form with spaces in names."""
    kind = rng.random()
    if kind < 0.25:
        joints = list(EVAL_CONFIGS.values())[rng.integers(len(EVAL_CONFIGS))]
        return keypoint_prompt(joints), list(joints)
    if kind < 0.65:
        count = int(rng.integers(1, 7))
        joints = [int(j) for j in rng.choice(len(JOINT_NAMES), size=count, replace=False)]
        return keypoint_prompt(joints), joints
    if kind < 0.85:
        text, names = INSTRUCTIONS[rng.integers(len(INSTRUCTIONS))]
        return text, [J[n] for n in names]
    count = int(rng.integers(1, 4))
    joints = [int(j) for j in rng.choice(len(JOINT_NAMES), size=count, replace=False)]
    spoken = [JOINT_NAMES[j].replace("_", " ") for j in joints]
    listed = spoken[0] if count == 1 else ", ".join(spoken[:-1]) + " and " + spoken[-1]
    return f"Could you tell me the coordinates of {listed}?", joints


class ChatEncoder:
    """Token ids of one training chat and the mask of the positions whose next token is scored."""

    def __init__(self, system_prompt=""):
        self.tok = ByteTokenizer()
        self.system_prompt = system_prompt
        self.image_pad = self.tok.id("<|image_pad|>")
        head = ""
        if system_prompt:
            head = f"<|im_start|>system\n{system_prompt}<|im_end|>\n"
        self.before_image = self.tok.encode(head + "<|im_start|>user\n<|vision_start|>")
        self.image_start = len(self.before_image)  # position of the first image token

    def encode(self, prompt, image_tokens, answer):
        before = self.before_image
        after = self.tok.encode("<|vision_end|>" + prompt + "<|im_end|>\n<|im_start|>assistant\n")
        answer_ids = self.tok.encode(answer)
        ids = before + [self.image_pad] * image_tokens + after + answer_ids
        target_mask = np.zeros(len(ids), dtype=bool)
        target_mask[len(ids) - len(answer_ids):] = True
        return np.array(ids, dtype=np.int64), target_mask
