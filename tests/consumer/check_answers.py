"""check_answers.py VERSION ANSWER...: each ANSWER file holds the version its program reported on
the first line and a result JSON (docs/json-schema.md) after it (or only the JSON, for the CLI's
--json file: then its version is that of runtime.version alone). Every answer must carry
runtime.version == VERSION, answer the frame (a box or keypoints, no parser problems) and equal
the others except for timings and the image path."""
import json
import sys


def load(path):
    with open(path) as f:
        text = f.read()
    reported = None
    if not text.lstrip().startswith("{"):
        reported, text = text.split("\n", 1)
    return reported, json.loads(text)


def main():
    version, paths = sys.argv[1], sys.argv[2:]
    answers = []
    for path in paths:
        reported, answer = load(path)
        if reported is not None and reported != version:
            sys.exit(f"{path}: the program reports version {reported!r}, the package is {version!r}")
        if answer.get("runtime", {}).get("version") != version:
            sys.exit(f"{path}: runtime.version is {answer.get('runtime')!r}, expected {version!r}")
        for key in ("raw_text", "bbox", "keypoints_2d", "keypoints_3d", "problems", "input", "timings_ms"):
            if key not in answer:
                sys.exit(f"{path}: the result has no {key!r}")
        visible = [name for name, xyz in answer["keypoints_3d"].items() if xyz is not None]
        if not visible or answer["problems"]:
            sys.exit(f"{path}: no usable answer (3D joints {visible}, problems {answer['problems']})")
        answers.append({k: v for k, v in answer.items() if k not in ("timings_ms", "image")})
    for path, answer in zip(paths[1:], answers[1:]):
        if answer != answers[0]:
            sys.exit(f"{path} differs from {paths[0]}:\n{json.dumps(answer)}\n{json.dumps(answers[0])}")
    print(f"check_answers: {len(paths)} answers agree, runtime {version}, joints {sorted(visible)}")


main()
