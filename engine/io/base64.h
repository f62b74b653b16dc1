#pragma once
// Base64 (RFC 4648, standard alphabet, padded): data URIs in glTF files, images in LLM requests and viewer replies.
#include <string>
#include <string_view>

namespace splatrel {

std::string base64Encode(std::string_view bytes);

}  // namespace splatrel
