// Atomic file output: everything is written to "<path>.tmp-<pid>" and renamed over <path> on commit(),
// so a killed or failed run never leaves a truncated file that looks complete. An uncommitted
// AtomicFile removes its temporary in the destructor. Throws Error(Output) when the file cannot be written.
#pragma once
#include <fstream>
#include <string>
#include <vector>

namespace inflatable {

class AtomicFile {
 public:
  explicit AtomicFile(std::string path, bool binary = false);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  std::ostream& stream() { return out_; }
  const std::string& path() const { return path_; }
  void commit();  // flush, close, rename over the final path

 private:
  std::string path_, tmp_;
  std::ofstream out_;
  bool committed_ = false;
};

// Write a whole file atomically.
void write_file_atomic(const std::string& path, const std::string& contents, bool binary = false);

// A set of output files that must appear together: each file is written to a temporary name; commit_all()
// renames all of them. If the transaction is destroyed without commit_all() every temporary is removed,
// so a failed stage leaves no partial output.
class OutputTransaction {
 public:
  OutputTransaction() = default;
  ~OutputTransaction();
  OutputTransaction(const OutputTransaction&) = delete;
  OutputTransaction& operator=(const OutputTransaction&) = delete;

  // Returns the stream of a new staged file (owned by the transaction).
  std::ostream& open(const std::string& path, bool binary = false);
  void add(const std::string& path, const std::string& contents, bool binary = false);
  void commit_all();
  const std::vector<std::string>& paths() const { return final_paths_; }

 private:
  std::vector<std::string> final_paths_, tmp_paths_;
  std::vector<std::ofstream*> streams_;
  bool committed_ = false;
};

}  // namespace inflatable
