// The marker's edges in the image, from the homography (marker units -> pixels)
// and the decoded ID: which other edges a profile must keep clear of.
#pragma once

#include <opencv2/core.hpp>

#include "estimation/edge_samples.h"

namespace blurmatch::estimation {

// The image of the marker circle of centre (x, y) and radius `radius` (marker
// units) as a circle with slack (a perspective ellipse's deviation from it).
Obstacles::Circle imageCircle(const cv::Matx33d& markerToImage, double x, double y, double radius);

// Obstacles for profiles across the circular edge: the ID dots of `id`, the
// body's four sides and the quiet zone's border.
Obstacles diskObstacles(const cv::Matx33d& markerToImage, int id);

// Obstacles for profiles across side `side` (0: corner 0 -> 1, ... 3: corner 3 -> 0):
// the dots, the disk, the other three sides and the quiet zone's border.
Obstacles sideObstacles(const cv::Matx33d& markerToImage, int id, int side);

// Local scale of the homography at (x, y): pixels per marker unit (geometric mean).
double pixelsPerUnit(const cv::Matx33d& markerToImage, double x, double y);

}  // namespace blurmatch::estimation
