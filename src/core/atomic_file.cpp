#include "inflatable/core/atomic_file.hpp"

#include <unistd.h>

#include <cstdio>
#include <filesystem>

#include "inflatable/core/error.hpp"

namespace inflatable {

namespace {
std::string temp_name(const std::string& path) {
  return path + ".tmp-" + std::to_string(static_cast<long>(::getpid()));
}
[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw Error(ErrorKind::Output, path + ": " + what);
}
}  // namespace

AtomicFile::AtomicFile(std::string path, bool binary) : path_(std::move(path)), tmp_(temp_name(path_)) {
  out_.open(tmp_, binary ? std::ios::out | std::ios::binary | std::ios::trunc : std::ios::out | std::ios::trunc);
  if (!out_) fail(path_, "cannot open for writing");
}

AtomicFile::~AtomicFile() {
  if (!committed_) {
    out_.close();
    std::remove(tmp_.c_str());
  }
}

void AtomicFile::commit() {
  out_.flush();
  if (!out_) fail(path_, "write failed");
  out_.close();
  std::error_code ec;
  std::filesystem::rename(tmp_, path_, ec);
  if (ec) fail(path_, "cannot rename temporary file: " + ec.message());
  committed_ = true;
}

void write_file_atomic(const std::string& path, const std::string& contents, bool binary) {
  AtomicFile f(path, binary);
  f.stream().write(contents.data(), static_cast<std::streamsize>(contents.size()));
  f.commit();
}

OutputTransaction::~OutputTransaction() {
  for (auto* s : streams_) delete s;
  if (!committed_)
    for (const auto& t : tmp_paths_) std::remove(t.c_str());
}

std::ostream& OutputTransaction::open(const std::string& path, bool binary) {
  auto* s = new std::ofstream(temp_name(path), binary ? std::ios::out | std::ios::binary | std::ios::trunc
                                                      : std::ios::out | std::ios::trunc);
  streams_.push_back(s);
  final_paths_.push_back(path);
  tmp_paths_.push_back(temp_name(path));
  if (!*s) fail(path, "cannot open for writing");
  return *s;
}

void OutputTransaction::add(const std::string& path, const std::string& contents, bool binary) {
  std::ostream& s = open(path, binary);
  s.write(contents.data(), static_cast<std::streamsize>(contents.size()));
}

void OutputTransaction::commit_all() {
  for (std::size_t i = 0; i < streams_.size(); ++i) {
    streams_[i]->flush();
    if (!*streams_[i]) fail(final_paths_[i], "write failed");
    streams_[i]->close();
  }
  for (std::size_t i = 0; i < tmp_paths_.size(); ++i) {
    std::error_code ec;
    std::filesystem::rename(tmp_paths_[i], final_paths_[i], ec);
    if (ec) fail(final_paths_[i], "cannot rename temporary file: " + ec.message());
  }
  committed_ = true;
}

}  // namespace inflatable
