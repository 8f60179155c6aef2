// .vdb files: round trips, compression, half storage, descriptions.
#include <gtest/gtest.h>

#include <filesystem>

#include <openvdb/tools/LevelSetSphere.h>

#include "TestData.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/volume/VdbIo.h"

namespace vdbrecon {
namespace {

openvdb::FloatGrid::Ptr sphere() {
    initializeOpenVdb();
    auto g = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(1.0f, openvdb::Vec3f(0.0f),
                                                                      0.02f, 3.0f);
    g->setName("surface");
    g->insertMeta("source_file", openvdb::StringMetadata("sphere.ply"));
    g->insertMeta("world_offset",
                  openvdb::Vec3DMetadata(openvdb::Vec3d(632000.125, 4908000.5, 120.0)));
    return g;
}

TEST(VdbIo, RoundTripKeepsValuesAndMetadataAndBloscIsSmaller) {
    test::TempDir dir;
    const auto g = sphere();
    auto other = g->deepCopy();
    other->setName("segment_0001");
    writeVdbFile({g, other}, dir / "blosc.vdb");
    writeVdbFile({g, other}, dir / "zip.vdb", {VdbCompression::Zip, false});
    writeVdbFile({g, other}, dir / "none.vdb", {VdbCompression::None, false});
    const auto blosc = std::filesystem::file_size(dir / "blosc.vdb"),
               none = std::filesystem::file_size(dir / "none.vdb");
    EXPECT_LT(blosc, none);
    EXPECT_LT(std::filesystem::file_size(dir / "zip.vdb"), none);
    for (const char* name : {"blosc.vdb", "zip.vdb", "none.vdb"}) {
        const openvdb::GridPtrVec back = readVdbFile(dir / name);  // in name order
        ASSERT_EQ(back.size(), 2u) << name;
        EXPECT_EQ(back[0]->getName(), "segment_0001");
        auto f = openvdb::gridPtrCast<openvdb::FloatGrid>(back[1]);
        ASSERT_TRUE(f) << name;
        EXPECT_EQ(f->getName(), "surface");
        EXPECT_EQ(f->getGridClass(), openvdb::GRID_LEVEL_SET);
        EXPECT_EQ(f->metaValue<std::string>("source_file"), "sphere.ply");
        EXPECT_EQ(f->metaValue<openvdb::Vec3d>("world_offset"),
                  openvdb::Vec3d(632000.125, 4908000.5, 120.0));
        EXPECT_EQ(f->activeVoxelCount(), g->activeVoxelCount());
        auto acc = g->getConstAccessor();
        for (auto it = f->cbeginValueOn(); it; ++it)
            ASSERT_EQ(*it, acc.getValue(it.getCoord())) << name;
    }
}

TEST(VdbIo, HalfStorageHalvesTheFileAndKeepsThreeDigits) {
    test::TempDir dir;
    const auto g = sphere();
    writeVdbFile({g}, dir / "full.vdb", {VdbCompression::None, false});
    writeVdbFile({g}, dir / "half.vdb", {VdbCompression::None, true});
    EXPECT_FALSE(g->saveFloatAsHalf());  // the caller's grid is left as it was
    EXPECT_LT(std::filesystem::file_size(dir / "half.vdb"),
              0.7 * std::filesystem::file_size(dir / "full.vdb"));
    auto f = openvdb::gridPtrCast<openvdb::FloatGrid>(readVdbFile(dir / "half.vdb").at(0));
    auto acc = g->getConstAccessor();
    for (auto it = f->cbeginValueOn(); it; ++it) {
        ASSERT_NEAR(*it, acc.getValue(it.getCoord()), 1e-3 * 0.06) << it.getCoord();
    }
}

TEST(VdbIo, DescriptionListsEveryGrid) {
    test::TempDir dir;
    const auto g = sphere();
    writeVdbFile({g}, dir / "s.vdb");
    const auto info = describeVdbFile(dir / "s.vdb");
    ASSERT_EQ(info.size(), 1u);
    EXPECT_EQ(info[0].name, "surface");
    EXPECT_EQ(info[0].gridClass, "level set");
    EXPECT_EQ(info[0].valueType, "float");
    EXPECT_EQ(info[0].activeVoxels, g->activeVoxelCount());
    EXPECT_EQ(info[0].leafNodes, g->tree().leafCount());
    EXPECT_NEAR(info[0].voxelSize[0], 0.02, 1e-9);  // createLevelSetSphere takes a float voxel size
    EXPECT_NEAR(info[0].worldBounds.max()[0], 1.06, 0.03);  // radius plus the band
    bool offset = false;
    for (const auto& [k, v] : info[0].metadata)
        offset |= k == "world_offset" && v == "[632000.125, 4908000.5, 120]";
    EXPECT_TRUE(offset);
    EXPECT_THROW(describeVdbFile(dir / "missing.vdb"), IoError);
}

TEST(VdbIo, TruncatedFilesAreRefusedQuicklyAndFilesWithoutGridsRead) {
    // Every prefix of a real file is refused as incomplete before OpenVDB reads it: OpenVDB
    // trusts the lengths it finds, and a cut file made it allocate gigabytes.
    test::TempDir dir;
    const auto g = sphere();
    auto other = g->deepCopy();
    other->setName("second");
    writeVdbFile({g, other}, dir / "two.vdb");
    const std::string bytes = test::readBytes(dir / "two.vdb");
    ASSERT_GT(bytes.size(), 1000u);
    for (const std::size_t keep : {std::size_t{0}, std::size_t{8}, std::size_t{20},
                                   std::size_t{100}, bytes.size() / 2, bytes.size() - 1}) {
        SCOPED_TRACE(keep);
        test::writeBytes(dir / "cut.vdb", bytes.substr(0, keep));
        try {
            readVdbFile(dir / "cut.vdb");
            ADD_FAILURE() << "accepted";
        } catch (const InputError& e) {
            EXPECT_NE(std::string(e.what()).find("cut.vdb"), std::string::npos) << e.what();
        }
    }
    EXPECT_EQ(readVdbFile(dir / "two.vdb").size(), 2u);
    writeVdbFile({}, dir / "none.vdb");
    EXPECT_TRUE(readVdbFile(dir / "none.vdb").empty());
}

}  // namespace
}  // namespace vdbrecon
