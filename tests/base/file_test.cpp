#include "base/file.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <sys/resource.h>
#include <sys/stat.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "tests/temp_dir.h"

namespace rapid::base {
namespace {

namespace fs = std::filesystem;
using rapid::testing::TempDir;
using ::testing::HasSubstr;

class FileTest : public ::testing::Test {
 protected:
  /// Read with iostreams: a second reader, independent of the one under test.
  static std::string slurp(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
  }
  std::vector<std::string> names() const {
    std::vector<std::string> out;
    for (const auto& e : fs::directory_iterator(dir_)) out.push_back(e.path().filename().string());
    std::sort(out.begin(), out.end());
    return out;
  }

  const TempDir scratch_{"base-file"};
  const fs::path& dir_ = scratch_.path();
};

TEST_F(FileTest, ReadsWholeFilesOfEverySize) {
  for (const std::size_t n :
       {std::size_t{0}, std::size_t{1}, std::size_t{4095}, std::size_t{1} << 20}) {
    std::string bytes(n, '\0');
    for (std::size_t i = 0; i < n; ++i) bytes[i] = static_cast<char>((i * 7919) & 0xFF);
    const fs::path p = dir_ / "f.bin";
    std::ofstream(p, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(n));
    EXPECT_EQ(readFile(p), bytes) << n;
    std::string reused = "previous contents, longer than nothing";
    readFile(p, reused);
    EXPECT_EQ(reused, bytes) << n;
  }
}

TEST_F(FileTest, AReusedReadBufferGivesEachFileExactlyWhateverTheOrderOfSizes) {
  // Growing, shrinking and growing again: the bytes beyond a shorter file are stale, never read.
  FileReadBuffer buffer;
  for (const std::size_t n : {std::size_t{5000}, std::size_t{3}, std::size_t{0},
                              std::size_t{1} << 20, std::size_t{4096}, std::size_t{3} << 19}) {
    std::string bytes(n, '\0');
    for (std::size_t i = 0; i < n; ++i) bytes[i] = static_cast<char>((i * 31 + n) & 0xFF);
    const fs::path p = dir_ / "f.bin";
    std::ofstream(p, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(n));
    EXPECT_EQ(buffer.read(p), bytes) << n;
    EXPECT_EQ(buffer.bytes(), slurp(p)) << n;
  }
  EXPECT_THROW((void)buffer.read(dir_ / "absent.json"), FileError);
  EXPECT_THAT([&] { (void)buffer.read(dir_); },
              ::testing::ThrowsMessage<FileError>(HasSubstr(": cannot read: Is a directory")));
}

TEST_F(FileTest, ReadErrorsNameTheFileAndTheOsError) {
  try {
    (void)readFile(dir_ / "absent.json");
    FAIL() << "expected FileError";
  } catch (const FileError& e) {
    EXPECT_EQ(std::string(e.what()), (dir_ / "absent.json").string() +
                                         ": cannot open for reading: No such file or directory");
    EXPECT_EQ(e.osErrno(), ENOENT);
    EXPECT_EQ(e.path(), dir_ / "absent.json");
  }
  EXPECT_THAT([&] { (void)readFile(dir_); },
              ::testing::ThrowsMessage<FileError>(HasSubstr(": cannot read: Is a directory")));
}

// prefetchFile is a hint: it must return at once whatever the path names, and leave nothing
// behind. A FIFO would block an open(2) without O_NONBLOCK until a writer came: the test would
// hang there.
TEST_F(FileTest, APrefetchHintReturnsForAnyPathAndChangesNoFile) {
  const fs::path file = dir_ / "f.bin";
  const std::string bytes(100000, 'x');
  std::ofstream(file, std::ios::binary)
      .write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  prefetchFile(file);
  EXPECT_EQ(readFile(file), bytes);
  const fs::path fifo = dir_ / "pipe.csv";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  prefetchFile(fifo);
  prefetchFile(dir_ / "absent.csv");
  prefetchFile(dir_);
  EXPECT_THAT(names(), ::testing::ElementsAre("f.bin", "pipe.csv"));
}

TEST_F(FileTest, AtomicWriteCreatesAndReplacesLeavingNoTemporaryFile) {
  const fs::path p = dir_ / "out.json";
  writeFileAtomically(p, "first");
  EXPECT_EQ(slurp(p), "first");
  writeFileAtomically(p, "second, longer");
  EXPECT_EQ(slurp(p), "second, longer");
  writeFileAtomically(p, "");
  EXPECT_EQ(slurp(p), "");
  EXPECT_EQ(names(), std::vector<std::string>{"out.json"});
}

TEST_F(FileTest, AtomicWriteHonoursTheUmask) {
  const mode_t old = ::umask(027);
  writeFileAtomically(dir_ / "m", "x");
  ::umask(old);
  EXPECT_EQ(fs::status(dir_ / "m").permissions() & fs::perms::all,
            fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read);
}

// A write that fails half way (the file-size limit stops it at 16 bytes, as a full disk
// would) must leave the old file exactly as it was and no temporary file behind.
TEST_F(FileTest, AFailedWriteLeavesTheOldFileIntact) {
  const fs::path p = dir_ / "params.json";
  writeFileAtomically(p, "the old contents");
  rlimit old_limit{};
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &old_limit), 0);
  const auto old_handler = std::signal(SIGXFSZ, SIG_IGN);  // EFBIG instead of a signal
  rlimit small = old_limit;
  small.rlim_cur = 16;
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
  std::string message;
  try {
    writeFileAtomically(p, std::string(1000, 'n'));
  } catch (const FileError& e) {
    message = e.what();
  }
  ::setrlimit(RLIMIT_FSIZE, &old_limit);
  std::signal(SIGXFSZ, old_handler);
  EXPECT_THAT(message, HasSubstr(": cannot write: File too large"));
  EXPECT_THAT(message, HasSubstr((dir_ / "params.json.tmp.").string()));
  EXPECT_EQ(slurp(p), "the old contents");
  EXPECT_EQ(names(), std::vector<std::string>{"params.json"});
}

TEST_F(FileTest, AFailedRenameLeavesNoTemporaryFile) {
  const fs::path target = dir_ / "a_directory";
  fs::create_directories(target / "inside");  // rename(file, non-empty directory) fails
  try {
    writeFileAtomically(target, "x");
    FAIL() << "expected FileError";
  } catch (const FileError& e) {
    EXPECT_THAT(e.what(),
                HasSubstr(target.string() + ": cannot replace (rename from a_directory.tmp."));
    EXPECT_THAT(e.what(), HasSubstr("Is a directory"));
  }
  EXPECT_EQ(names(), std::vector<std::string>{"a_directory"});
}

TEST_F(FileTest, AMissingDirectoryIsReportedWithTheTemporaryPath) {
  EXPECT_THAT(
      [&] { writeFileAtomically(dir_ / "no" / "such.json", "x"); },
      ::testing::ThrowsMessage<FileError>(HasSubstr("cannot create: No such file or directory")));
}

TEST_F(FileTest, OutputFileStreamsThenRenamesDurably) {
  const fs::path partial = dir_ / "t.csv.partial";
  {
    OutputFile out(partial);
    out.write("header\n");
    out.write("row 1\n");
    out.sync();
    out.close();
    EXPECT_FALSE(out.isOpen());
    EXPECT_THROW(out.write("late"), FileError);
  }
  renameDurably(partial, dir_ / "t.csv");
  EXPECT_EQ(slurp(dir_ / "t.csv"), "header\nrow 1\n");
  {
    OutputFile abandoned(partial);
    abandoned.write("kept by the destructor");
  }
  EXPECT_EQ(slurp(partial), "kept by the destructor");
  EXPECT_THAT([&] { renameDurably(dir_ / "absent", dir_ / "x"); },
              ::testing::ThrowsMessage<FileError>(HasSubstr("absent: cannot rename to ")));
}

}  // namespace
}  // namespace rapid::base
