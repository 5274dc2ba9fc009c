# Which tests each suite run takes; sourced by scripts/test.sh, sanitize.sh, test-arm.sh and
# test-x86-isas.sh, and by .ci/run.
#
# The serve soak (5,000 requests, tests/serve/serve_soak_test.cpp) runs once, natively, as a
# .ci/run step of its own: a ctest -E/-R regex.
TAIHRI_SOAK_TESTS='ServeSoak\.'
# What the runs on another kernel path take (the forced x86 paths, the emulated ARM cores below
# the first): every dispatched kernel against its generic twin, the quantized formats, the f32 and
# quantized forward passes against their references, and the demo model's answers in f32, q8 and
# q4. The other areas never call a kernel, or reach the kernels only through the code these test
# (sessions, the CLI, the server): their answers cannot differ between paths.
TAIHRI_KERNEL_PATH_AREAS='^(kernels|quant|forward|demo)$'
# Within those, tests whose subject does not depend on the path: a frame's questions against
# separate runs (both on one path) costs three minutes under qemu.
TAIHRI_PATH_INDEPENDENT_TESTS='DemoModel\.QuestionsOnOneFrameAnswerAsSeparateRuns'
# The soak and the path-independent tests, as one ctest -E regex.
TAIHRI_OTHER_PATH_EXCLUDE="$TAIHRI_SOAK_TESTS|$TAIHRI_PATH_INDEPENDENT_TESTS"
