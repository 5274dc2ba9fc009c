"""TAIHRI keypoints from Python: ctypes over libtaihri.so (include/taihri/taihri_c.h).

    import numpy as np, taihri
    with taihri.Session("taihri-demo-q8.taihri", threads=2) as session:
        answer = session.run(rgb, fx=976.8, cx=441.0, cy=321.1, prompt="Shake my right hand.")
        print(answer["keypoints_3d"])

`run` returns the JSON object `taihri run --json` writes (docs/json-schema.md) as a dict, less
"image"; answer["confidence"][joint] says how far to trust each joint (std_px, std_m, mass_5,
at_border, in_frame). Errors raise taihri.Error with the library's message.

The library is found through $TAIHRI_LIBRARY (a path to libtaihri.so), else the dynamic
loader's search path (an installed libtaihri.so.0 or libtaihri.so).
"""

import ctypes
import json
import os
import threading

import numpy as np

__all__ = ["Error", "Frame", "Session", "load_library", "version"]


class Error(Exception):
    """A failed library call; `status` is the taihri_status code."""

    def __init__(self, message, status):
        super().__init__(message)
        self.status = status


# taihri_status
_OK = 0
_STATUS_NAMES = {1: "invalid argument", 2: "model", 3: "out of memory", 4: "internal"}

# taihri_image_layout, by (channels, colour order)
_LAYOUTS = {(3, "rgb"): 0, (4, "rgb"): 1, (3, "bgr"): 2, (1, "rgb"): 3, (1, "bgr"): 3}
_BOX_MODES = {"optional": 0, "on": 1, "off": 2}
_BIN_DECODINGS = {None: 0, "argmax": 1, "median": 2}


class _Image(ctypes.Structure):
    _fields_ = [("data", ctypes.POINTER(ctypes.c_uint8)), ("width", ctypes.c_int),
                ("height", ctypes.c_int), ("stride", ctypes.c_size_t), ("layout", ctypes.c_int)]


class _Intrinsics(ctypes.Structure):
    _fields_ = [("fx", ctypes.c_double), ("fy", ctypes.c_double), ("cx", ctypes.c_double),
                ("cy", ctypes.c_double)]


class _Request(ctypes.Structure):
    _fields_ = [("instruction", ctypes.c_char_p), ("keypoints", ctypes.c_char_p), ("box", ctypes.c_int),
                ("max_new_tokens", ctypes.c_int), ("repetition_penalty", ctypes.c_double),
                ("crop", ctypes.c_int), ("any_order", ctypes.c_int), ("bin_decoding", ctypes.c_int),
                ("task", ctypes.c_char_p), ("extrinsics", ctypes.POINTER(ctypes.c_double))]


_library = None
_library_lock = threading.Lock()


def load_library(path=None):
    """Loads libtaihri once (from `path`, $TAIHRI_LIBRARY or the loader's search path)."""
    global _library
    with _library_lock:
        if _library is not None:
            return _library
        chosen = path or os.environ.get("TAIHRI_LIBRARY")
        candidates = [chosen] if chosen else ["libtaihri.so.0", "libtaihri.so"]
        errors = []
        for candidate in candidates:
            try:
                lib = ctypes.CDLL(candidate)
                break
            except OSError as e:
                errors.append(str(e))
        else:
            raise Error("cannot load libtaihri (set TAIHRI_LIBRARY to the path of libtaihri.so): " +
                        "; ".join(errors), 2)
        lib.taihri_last_error.restype = ctypes.c_char_p
        lib.taihri_request_init.argtypes = [ctypes.POINTER(_Request)]
        lib.taihri_session_open.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.POINTER(ctypes.c_void_p)]
        lib.taihri_session_close.argtypes = [ctypes.c_void_p]
        lib.taihri_run.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Image), ctypes.POINTER(_Intrinsics),
                                   ctypes.POINTER(_Request), ctypes.POINTER(ctypes.c_void_p)]
        lib.taihri_result_free.argtypes = [ctypes.c_void_p]
        lib.taihri_result_json.argtypes = [ctypes.c_void_p]
        lib.taihri_result_json.restype = ctypes.c_char_p
        lib.taihri_encode_frame.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Image), ctypes.POINTER(_Intrinsics),
                                            ctypes.POINTER(_Request), ctypes.POINTER(ctypes.c_void_p)]
        lib.taihri_ask.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.POINTER(_Request),
                                   ctypes.POINTER(ctypes.c_void_p)]
        lib.taihri_frame_free.argtypes = [ctypes.c_void_p]
        lib.taihri_version.restype = ctypes.c_char_p
        _library = lib
        return lib


def version():
    """The loaded libtaihri's version, "major.minor.patch" (as `taihri --version`)."""
    return load_library().taihri_version().decode()


def _check(lib, status):
    if status != _OK:
        message = lib.taihri_last_error().decode("utf-8", "replace")
        raise Error(f"taihri: {message} ({_STATUS_NAMES.get(status, status)})", status)


def _image_struct(image, colour):
    """The taihri_image viewing `image` (HxW, HxWx1, HxWx3 or HxWx4 uint8) and the array it views."""
    if colour not in ("rgb", "bgr"):
        raise Error(f"colour must be 'rgb' or 'bgr', not {colour!r}", 1)
    array = np.asarray(image)
    if array.dtype != np.uint8:
        raise Error(f"image must be uint8, not {array.dtype}", 1)
    if array.ndim == 3 and array.shape[2] == 1:
        array = array[:, :, 0]
    channels = 1 if array.ndim == 2 else (array.shape[2] if array.ndim == 3 else 0)
    if channels == 4 and colour == "bgr":
        raise Error("four-channel images must be RGBA (convert BGRA first)", 1)
    layout = _LAYOUTS.get((channels, colour))
    if layout is None:
        raise Error(f"image must be HxW, HxWx3 or HxWx4 ({colour}), not shape {array.shape}", 1)
    # Rows may be padded (a crop of a larger frame); pixels within a row must be packed.
    if array.ndim == 3:
        packed_rows = array.strides[2] == 1 and array.strides[1] == channels
    else:
        packed_rows = array.strides[1] == 1
    if not packed_rows or array.strides[0] <= 0:
        array = np.ascontiguousarray(array)
    height, width = array.shape[:2]
    struct = _Image(array.ctypes.data_as(ctypes.POINTER(ctypes.c_uint8)), width, height,
                    array.strides[0], layout)
    return struct, array


def _text(value, what):
    if value is None:
        return None
    if not isinstance(value, str):
        raise Error(f"{what} must be a string, not {type(value).__name__}", 1)
    return value.encode("utf-8")


class _Owned:
    """A library handle freed once, by close(), the end of a with-block or garbage collection."""

    _handle = None

    def _free(self, handle):
        raise NotImplementedError

    def close(self):
        if self._handle:
            self._free(self._handle)
            self._handle = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        self.close()


class Session(_Owned):
    """One loaded model. Calls on a session are serialised; open several for parallel runs."""

    def __init__(self, model, threads=0, library=None):
        self._lib = load_library(library)
        self._lock = threading.Lock()
        handle = ctypes.c_void_p()
        _check(self._lib, self._lib.taihri_session_open(os.fsencode(model), int(threads), ctypes.byref(handle)))
        self._handle = handle

    def _free(self, handle):
        self._lib.taihri_session_close(handle)

    def _open(self):
        if not getattr(self, "_handle", None):
            raise Error("the session is closed", 1)
        return self._handle

    def _request(self, prompt=None, keypoints=None, task=None, extrinsics=None, box="optional", max_new_tokens=0,
                 repetition_penalty=None, crop=0, any_order=False, bin_decoding=None):
        """A taihri_request and the ctypes objects it points into (kept alive with it)."""
        request = _Request()
        self._lib.taihri_request_init(ctypes.byref(request))
        if prompt is not None and keypoints is not None:
            raise Error("give prompt or keypoints, not both", 1)
        request.instruction = _text(prompt, "prompt")
        if keypoints is not None and not isinstance(keypoints, str):
            keypoints = ",".join(keypoints)
        request.keypoints = _text(keypoints, "keypoints")
        request.task = _text(task, "task")
        if box not in _BOX_MODES:
            raise Error(f"box must be one of {sorted(_BOX_MODES)}, not {box!r}", 1)
        request.box = _BOX_MODES[box]
        if bin_decoding not in _BIN_DECODINGS:
            raise Error(f"bin_decoding must be 'argmax' or 'median', not {bin_decoding!r}", 1)
        request.bin_decoding = _BIN_DECODINGS[bin_decoding]
        for name, value in (("max_new_tokens", max_new_tokens), ("crop", crop)):
            if int(value) != value or value < 0:
                raise Error(f"{name} must be a non-negative integer, not {value!r}", 1)
        request.max_new_tokens = int(max_new_tokens)
        request.crop = int(crop)
        request.repetition_penalty = -1.0 if repetition_penalty is None else float(repetition_penalty)
        request.any_order = int(bool(any_order))
        transform = None
        if extrinsics is not None:
            matrix = np.asarray(extrinsics, dtype=np.float64)
            if matrix.shape != (4, 4):
                raise Error(f"extrinsics must be a 4x4 matrix, not shape {matrix.shape}", 1)
            transform = (ctypes.c_double * 16)(*matrix.ravel())
            request.extrinsics = ctypes.cast(transform, ctypes.POINTER(ctypes.c_double))
        return request, transform

    def _answer(self, call):
        result = ctypes.c_void_p()
        with self._lock:
            _check(self._lib, call(ctypes.byref(result)))
        try:
            return json.loads(self._lib.taihri_result_json(result).decode("utf-8"))
        finally:
            self._lib.taihri_result_free(result)

    def run(self, image, fx, cx, cy, fy=None, colour="rgb", **question):
        """Keypoints for one image: a dict of the result JSON (docs/json-schema.md).

        image: uint8 numpy array, HxWx3 (`colour` "rgb" or "bgr"), HxWx4 RGBA or HxW grey.
        fx, fy, cx, cy: pixel intrinsics of that image (fy defaults to fx).
        The question: prompt (free text) or keypoints (joint names, a list or "a,b,c"); task
        (hand_shake, hug, ...) requests its joints when neither is given and adds "task";
        extrinsics (the 4x4 camera-to-base transform in metres) adds "keypoints_robot"; box,
        max_new_tokens, repetition_penalty, crop, any_order, bin_decoding as `taihri run`'s flags.
        """
        handle = self._open()
        image_struct, _pixels = _image_struct(image, colour)
        intrinsics = _Intrinsics(float(fx), float(fx if fy is None else fy), float(cx), float(cy))
        request, _transform = self._request(**question)
        return self._answer(lambda out: self._lib.taihri_run(handle, ctypes.byref(image_struct),
                                                             ctypes.byref(intrinsics), ctypes.byref(request), out))

    def encode(self, image, fx, cx, cy, fy=None, colour="rgb", crop=0):
        """Encodes a frame once for several questions (`ask`); the arguments are run()'s."""
        handle = self._open()
        image_struct, _pixels = _image_struct(image, colour)
        intrinsics = _Intrinsics(float(fx), float(fx if fy is None else fy), float(cx), float(cy))
        request, _ = self._request(crop=crop)
        frame = ctypes.c_void_p()
        with self._lock:
            _check(self._lib, self._lib.taihri_encode_frame(handle, ctypes.byref(image_struct), ctypes.byref(intrinsics),
                                                            ctypes.byref(request), ctypes.byref(frame)))
        return Frame(self, frame)

    def ask(self, frame, **question):
        """One question (run()'s question arguments) about an encoded frame: the answer run()
        gives for that image and question, with "question" (its index) and "frame_reused"."""
        handle = self._open()
        if not isinstance(frame, Frame) or frame._session is not self or not frame._handle:
            raise Error("ask needs an open Frame that this session encoded", 1)
        request, _transform = self._request(**question)
        return self._answer(lambda out: self._lib.taihri_ask(handle, frame._handle, ctypes.byref(request), out))


class Frame(_Owned):
    """A frame encoded by Session.encode; freed by close() or when collected."""

    def __init__(self, session, handle):
        self._session = session
        self._handle = handle

    def _free(self, handle):
        self._session._lib.taihri_frame_free(handle)
