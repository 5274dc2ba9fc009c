// Several questions on one encoded frame: every answer is token for token the answer of a
// separate run, whatever was asked before and whichever frame ran in between; only the first
// question pays for the frame.
#include <gtest/gtest.h>

#include <vector>

#include "taihri/error.h"
#include "taihri/session.h"
#include "tiny_sessions.h"

namespace taihri {
namespace {

std::vector<Question> questions() {
  std::vector<Question> q(5);
  q[0].joints = {"right_shoulder", "right_elbow", "right_wrist"};
  q[1].instruction = "Shake my right hand.";
  q[2].joints = {"left_wrist"};
  q[2].options.box = BoxMode::kOn;
  q[3].joints = {"left_hip", "head", "right_ankle"};
  q[3].options.any_order = true;
  q[4].joints = {"right_wrist"};
  q[4].options.constrained = false;
  q[4].options.max_new_tokens = 24;
  for (Question& each : q) {
    if (!each.options.max_new_tokens) each.options.max_new_tokens = 200;
  }
  return q;
}

Request with(const Request& frame, const Question& q) {
  Request r = frame;
  r.instruction = q.instruction;
  r.joints = q.joints;
  const RequestOptions frame_options = frame.options;
  r.options = q.options;
  r.options.crop = frame_options.crop;
  r.options.min_pixels = frame_options.min_pixels;
  r.options.max_pixels = frame_options.max_pixels;
  return r;
}

void expect_same_answers(Session& session) {
  const Request frame_request = small_request();
  Request other = small_request();
  other.intrinsics = {350, 350, 150, 100};  // another focal unification: another frame
  std::vector<Result> separate;
  for (const Question& q : questions()) separate.push_back(session.run(with(frame_request, q)));

  const std::shared_ptr<EncodedFrame> frame = session.encode_frame(frame_request);
  const std::shared_ptr<EncodedFrame> other_frame = session.encode_frame(other);
  for (size_t i = 0; i < questions().size(); ++i) {
    // Another frame's question between two of this frame's makes the cache change hands.
    if (i == 2) session.ask(*other_frame, questions()[0]);
    const Result r = session.ask(*frame, questions()[i]);
    EXPECT_EQ(r.keypoints.raw_text, separate[i].keypoints.raw_text) << "question " << i;
    EXPECT_EQ(r.timings.generated_tokens, separate[i].timings.generated_tokens) << "question " << i;
    EXPECT_EQ(r.timings.prompt_tokens, separate[i].timings.prompt_tokens) << "question " << i;
    EXPECT_EQ(r.timings.frame_reused, i > 0) << "question " << i;
    if (i > 0) {
      EXPECT_EQ(r.timings.vision_ms, 0) << "question " << i;
      EXPECT_EQ(r.timings.preprocess_ms, 0) << "question " << i;
    } else {
      EXPECT_GT(r.timings.vision_ms, 0);
    }
  }
  // Asked again after all the others: still the same answer.
  EXPECT_EQ(session.ask(*frame, questions()[0]).keypoints.raw_text, separate[0].keypoints.raw_text);
  EXPECT_EQ(frame->image_tokens(), separate[0].timings.image_tokens);
}

TEST(FrameReuse, AnswersEqualSeparateRunsInTheStockVocabulary) { expect_same_answers(stock_session()); }

TEST(FrameReuse, AnswersEqualSeparateRunsInTheTaihriVocabulary) { expect_same_answers(taihri_vocab_session()); }

TEST(FrameReuse, AFrameBelongsToItsSession) {
  const std::shared_ptr<EncodedFrame> frame = stock_session().encode_frame(small_request());
  EXPECT_THROW(taihri_vocab_session().ask(*frame, questions()[0]), Error);
  Question empty;
  EXPECT_THROW(stock_session().ask(*frame, empty), Error);
  // A bad question leaves the frame usable.
  EXPECT_FALSE(stock_session().ask(*frame, questions()[2]).keypoints.raw_text.empty());
}

}  // namespace
}  // namespace taihri
