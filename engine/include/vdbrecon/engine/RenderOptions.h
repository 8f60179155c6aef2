#pragma once
/// @file RenderOptions.h
/// @brief Views and colourings of preview pictures; a light header (no OpenVDB) for option
/// tables.

namespace vdbrecon {

enum class View { Iso, Top, Front, Side };

enum class ColorMode {
    Normal,   ///< the surface normal as a colour
    Segment,  ///< a distinct colour per segment id (mesh segments, or grid index)
    Height,   ///< blue (low) to red (high) over the bounds' z range
};

}  // namespace vdbrecon
