
#ifndef PYTHONFMU_RESOURCEURI_HPP
#define PYTHONFMU_RESOURCEURI_HPP

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <optional>
#include <string>

namespace pythonfmu
{

// The local folder named by an FMI 2.0 fmuResourceLocation (a file URI, RFC 8089):
// file:/path, file:///path or file://localhost/path, percent-escapes decoded as
// UTF-8 bytes, query and fragment ignored. On failure returns nullopt and sets `why`.
inline std::optional<std::string> resourceUriToPath(const char* uri, std::string& why)
{
    if (uri == nullptr || *uri == '\0') {
        why = "the resource location is empty";
        return std::nullopt;
    }
    std::string text(uri);
    const std::string scheme = "file:";
    if (text.size() < scheme.size() ||
        !std::equal(scheme.begin(), scheme.end(), text.begin(), [](char a, char b) { return a == std::tolower(b); })) {
        why = "the resource location '" + text + "' is not a file: URI";
        return std::nullopt;
    }
    std::string rest = text.substr(scheme.size());
    const auto end = rest.find_first_of("?#");
    if (end != std::string::npos) rest.resize(end);
    if (rest.rfind("//", 0) == 0) {
        const auto slash = rest.find('/', 2);
        const std::string authority = rest.substr(2, slash == std::string::npos ? std::string::npos : slash - 2);
        if (!authority.empty() && authority != "localhost") {
            why = "the resource location '" + text + "' names the host '" + authority + "' (only local files)";
            return std::nullopt;
        }
        rest = slash == std::string::npos ? std::string() : rest.substr(slash);
    }
    if (rest.empty() || rest[0] != '/') {
        why = "the resource location '" + text + "' has no absolute path";
        return std::nullopt;
    }
    std::string path;
    for (std::size_t i = 0; i < rest.size(); ++i) {
        if (rest[i] != '%') {
            path += rest[i];
            continue;
        }
        if (i + 2 >= rest.size() || !std::isxdigit(static_cast<unsigned char>(rest[i + 1])) ||
            !std::isxdigit(static_cast<unsigned char>(rest[i + 2]))) {
            why = "the resource location '" + text + "' has a malformed percent-escape";
            return std::nullopt;
        }
        const char byte = static_cast<char>(std::stoi(rest.substr(i + 1, 2), nullptr, 16));
        if (byte == '\0') {
            why = "the resource location '" + text + "' contains %00";
            return std::nullopt;
        }
        path += byte;
        i += 2;
    }
    while (path.size() > 1 && path.back() == '/') path.pop_back();
    std::error_code ec;
    if (!std::filesystem::is_directory(path, ec)) {
        why = "the resource location '" + text + "' is not a folder ('" + path + "')";
        return std::nullopt;
    }
    return path;
}

} // namespace pythonfmu

#endif // PYTHONFMU_RESOURCEURI_HPP
