#pragma once
/// @file Image.h
/// @brief Pictures in memory and their files: PNG (8-bit RGBA) and OpenEXR (half RGBA plus
/// a float depth channel Z).

#include <cstddef>
#include <filesystem>
#include <vector>

namespace vdbrecon {

/// An image: RGBA in [0, 1] (alpha 0 where nothing is hit), and per pixel the distance
/// from the camera to the surface (infinity where nothing is hit). Row 0 is the top.
struct Image {
    int width = 0, height = 0;
    std::vector<float> rgba;
    std::vector<float> depth;
    std::size_t covered() const;  ///< pixels with a surface
};

/// @brief Writes @p image as 8-bit RGBA PNG or half RGBA + float Z OpenEXR, chosen by the
/// extension (.png, .exr), atomically.
/// @throw InputError for another extension; IoError when writing fails.
void writeImage(const Image& image, const std::filesystem::path& path);

}  // namespace vdbrecon
