// The debug page `taihri serve` answers GET / with: one static HTML+JS file
// (apps/serve/debug_page.html, compiled in) that posts a chosen frame and question to
// /v1/keypoints and draws the answer's keypoints over the frame.
#pragma once

namespace taihri::app {

const char* debug_page_html();

}  // namespace taihri::app
