// The blur kernel the compositor convolves the rendered object with: the PSF
// of the estimator's family, integrated over each pixel-sized cell of offsets.
//
// The PSF is built on a fine grid (kFineCellsPerPx cells per pixel along each
// axis; each fine cell weighted by the PSF at its centre), then the fine cells
// are summed into pixel cells: K(dx, dy) is the PSF's mass over
// [dx - 1/2, dx + 1/2] x [dy - 1/2, dy + 1/2] px. The rendered object already
// integrates over each pixel (supersampling), so the pixel aperture is not in K.
//   exact: disk(r) swept along the segment from -l to +l at theta (image +x
//          towards +y, y down): the disk's indicator averaged over
//          ceil(2 l F) + 1 evenly spaced positions, each position carrying the
//          same mass over the fine cells its disk covers.
//   paper: the uniform ellipse of semi-axes r + l (along theta) and r (Eq. 5).
// A disk or ellipse axis narrower than one fine cell is taken as 0.75 fine cells
// (the kernel stays normalised and continuous as r -> 0).
#pragma once

#include <opencv2/core.hpp>

#include "config/status.h"
#include "render/render_types.h"

namespace blurmatch::render {

inline constexpr int kFineCellsPerPx = 16;
inline constexpr double kMaxBlurPx = 64.0;  // r + l beyond this is refused
inline constexpr double kGaussianReach = 4.0;  // an extra Gaussian's kernel reaches 4 sigma (6e-5 of it beyond)

// With an extra Gaussian (BlurSpec::gaussianSigmaPx), the fine grid is
// convolved with it (sampled on the same grid) before the cells are summed.
//
// The half-width R of the kernel: ceil(r + l + 4 sigma + 1/sqrt(2)), 0 for no blur.
int blurKernelRadius(const BlurSpec& blur);

// (2R + 1) x (2R + 1) CV_32FC1, summing to 1, row dy + R, column dx + R.
// InvalidArgument when r or l is negative, not finite, or r + l > kMaxBlurPx.
Expected<cv::Mat> buildBlurKernel(const BlurSpec& blur);

}  // namespace blurmatch::render
