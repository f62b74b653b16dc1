#pragma once
// Where a dataset's supervision files are: each frame's image, masks and answers, the Set-of-Mark folder, the store.
#include <string>
#include <vector>

namespace splatrel {

// Where one training image's 2D supervision lives (docs/formats.md, "Supervision layout").
struct SupervisionFrame {
  std::string stem;        // image file name without extension: the key of every per-image file
  std::string imagePath;   // the RGB(A) image
  std::string maskPath;    // 16-bit id PNG or SAM JSON; empty when the image has none
  std::string answerPath;  // the LLM answer (.json or raw .txt); empty when not asked yet
};

// The frames of DATA (nerfstudio transforms.json or Blender transforms_train.json), with their supervision
// files resolved: masks from the frame's `mask_file_path`, else masks/STEM.png, else masks/STEM.json; answers
// from `answersDir`/STEM.{json,txt} when given, else the frame's `answer_file_path`, else answers/STEM.{json,txt}.
std::vector<SupervisionFrame> supervisionFrames(const std::string& dataDir, const std::string& answersDir = "");

// The folder a dataset's Set-of-Mark images go to, and the image of one frame.
std::string somDir(const std::string& dataDir);
std::string somImagePath(const std::string& dataDir, const std::string& stem);

// The relationship store `supervise` writes and `fit --fields` reads: `given` (--store, -o) where set, else
// DATA/relations/store.bin.
std::string relationStorePath(const std::string& dataDir, const std::string& given = "");

}  // namespace splatrel
