// PNG (libpng's simplified API) and OpenEXR output of rendered images.
#include "vdbrecon/base/Image.h"

#include <png.h>

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfOutputFile.h>
#include <half.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "vdbrecon/base/AtomicFile.h"
#include "vdbrecon/base/Error.h"

namespace vdbrecon {

namespace {

void writePng(const Image& img, const std::filesystem::path& path,
              const std::filesystem::path& temp) {
    std::vector<std::uint8_t> bytes(img.rgba.size());
    for (std::size_t i = 0; i < bytes.size(); ++i) {
        bytes[i] =
            static_cast<std::uint8_t>(std::lround(std::clamp(img.rgba[i], 0.0f, 1.0f) * 255.0f));
    }
    png_image png{};
    png.version = PNG_IMAGE_VERSION;
    png.width = static_cast<png_uint_32>(img.width);
    png.height = static_cast<png_uint_32>(img.height);
    png.format = PNG_FORMAT_RGBA;
    if (!png_image_write_to_file(&png, temp.c_str(), 0, bytes.data(), img.width * 4, nullptr)) {
        const std::string why = png.message;
        png_image_free(&png);
        throw IoError(path, "cannot write PNG: " + why);
    }
}

void writeExr(const Image& img, const std::filesystem::path& path,
              const std::filesystem::path& temp) {
    const std::size_t n = static_cast<std::size_t>(img.width) * img.height;
    std::vector<half> channel[4];
    for (int c = 0; c < 4; ++c) {
        channel[c].resize(n);
        for (std::size_t i = 0; i < n; ++i) channel[c][i] = half(img.rgba[i * 4 + c]);
    }
    try {
        Imf::Header header(img.width, img.height);
        const char* names[4] = {"R", "G", "B", "A"};
        for (const char* name : names) header.channels().insert(name, Imf::Channel(Imf::HALF));
        header.channels().insert("Z", Imf::Channel(Imf::FLOAT));
        Imf::FrameBuffer frame;
        for (int c = 0; c < 4; ++c) {
            frame.insert(names[c], Imf::Slice(Imf::HALF, reinterpret_cast<char*>(channel[c].data()),
                                              sizeof(half), sizeof(half) * img.width));
        }
        frame.insert("Z", Imf::Slice(Imf::FLOAT,
                                     reinterpret_cast<char*>(const_cast<float*>(img.depth.data())),
                                     sizeof(float), sizeof(float) * img.width));
        Imf::OutputFile file(temp.c_str(), header);
        file.setFrameBuffer(frame);
        file.writePixels(img.height);
    } catch (const std::exception& e) {
        throw IoError(path, std::string("cannot write EXR: ") + e.what());
    }
}

}  // namespace

std::size_t Image::covered() const {
    std::size_t n = 0;
    for (std::size_t i = 3; i < rgba.size(); i += 4) n += rgba[i] > 0;
    return n;
}

void writeImage(const Image& image, const std::filesystem::path& path) {
    const std::string ext = path.extension().string();
    if (ext != ".png" && ext != ".exr")
        throw InputError(path, "pictures are written as .png or .exr");
    if (image.width <= 0 || image.height <= 0) throw InputError(path, "empty image");
    AtomicFile out(path, AtomicFile::Mode::ByName);
    if (ext == ".png") {
        writePng(image, path, out.tempPath());
    } else {
        writeExr(image, path, out.tempPath());
    }
    out.commit();
}

}  // namespace vdbrecon
