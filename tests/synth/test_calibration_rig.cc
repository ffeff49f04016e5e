// Simulated calibration captures (synth/calibration_rig.h): every board wholly inside the
// image, the poses as specified, and the rendered photographs the rig's.
#include <gtest/gtest.h>

#include <cmath>

#include "support/test_support.h"
#include "vdbscan/core/error.h"
#include "vdbscan/synth/calibration_rig.h"

namespace vdbscan {
namespace {

TEST(CalibrationRig, TurntableCaptureKeepsEveryBoardInsideTheImage) {
  const TurntableCapture c = makeTurntableCapture(TurntableCaptureSpec{}, simulatedBoard());
  ASSERT_EQ(c.positions, 24);
  ASSERT_EQ(c.cam_from_board.size(), 72u);
  for (std::size_t i = 0; i < c.cam_from_board.size(); ++i)
    EXPECT_TRUE(boardInsideImage(c.camera, c.cam_from_board[i], simulatedBoard(), 10)) << "view " << i;
  // A board that cannot fit is refused with the view named.
  TurntableCaptureSpec tight;
  tight.distance = 150;
  EXPECT_THROW(makeTurntableCapture(tight, simulatedBoard()), InputError);
}

TEST(CalibrationRig, StereoRigPosesAndPhotographs) {
  StereoRigSpec spec;
  spec.pairs = 3;
  const BoardSpec board = simulatedBoard();
  const StereoRig rig = makeStereoRig(spec, board);
  ASSERT_EQ(rig.left_from_board.size(), 3u);
  EXPECT_TRUE(rig.right_from_left.isApprox(StereoRigSpec::defaultRightFromLeft()));
  for (const auto& T : rig.left_from_board) {
    EXPECT_TRUE(boardInsideImage(rig.left, T, board, 10));
    EXPECT_TRUE(boardInsideImage(rig.right, rig.right_from_left * T, board, 10));
    // The board centre is where the spec puts it.
    const Eigen::Vector3d centre =
        T * Eigen::Vector3d((board.cols - 1) * board.square / 2, (board.rows - 1) * board.square / 2, 0);
    EXPECT_LT((centre - spec.board_centre_in_left).norm(), 1e-9);
  }
  const StereoImages images = renderStereoRig(rig, board, simulatedPhotoOptions());
  ASSERT_EQ(images.left.size(), 3u);
  ASSERT_EQ(images.right.size(), 3u);
  const ChessboardRenderer right(board, rig.right, simulatedPhotoOptions());
  cv::Mat diff;
  cv::absdiff(images.right[2], right.render(rig.right_from_left * rig.left_from_board[2], 102), diff);
  EXPECT_EQ(cv::countNonZero(diff), 0);  // pair i's right image: noise seed 100 + i
  spec.tilt_deg = 85;
  EXPECT_THROW(spec.validate(), InputError);
}

}  // namespace
}  // namespace vdbscan
