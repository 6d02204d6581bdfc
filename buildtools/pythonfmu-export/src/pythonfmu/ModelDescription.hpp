
#ifndef PYTHONFMU_MODELDESCRIPTION_HPP
#define PYTHONFMU_MODELDESCRIPTION_HPP

#include <cctype>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <string>

namespace pythonfmu
{

// What the export library needs of modelDescription.xml: the GUID and, per value
// reference, each variable's name, type and causality/variability (to enforce who
// may set what, and to name variables in messages).
struct VariableInfo
{
    std::string name;
    std::string type; // Real, Integer, Boolean or String
    std::string causality;
    std::string variability;
};

struct ModelDescription
{
    std::string guid;
    std::map<unsigned int, std::map<std::string, VariableInfo>> variables; // vr -> type -> variable

    const VariableInfo* find(unsigned int vr, const std::string& type) const
    {
        const auto byVr = variables.find(vr);
        if (byVr == variables.end()) return nullptr;
        const auto byType = byVr->second.find(type);
        return byType == byVr->second.end() ? nullptr : &byType->second;
    }
};

namespace detail
{

inline std::string xmlUnescape(const std::string& s)
{
    static const std::pair<const char*, char> entities[] = {
        {"&amp;", '&'}, {"&lt;", '<'}, {"&gt;", '>'}, {"&quot;", '"'}, {"&apos;", '\''}};
    std::string out;
    for (std::size_t i = 0; i < s.size(); ++i) {
        bool replaced = false;
        if (s[i] == '&') {
            for (const auto& [entity, ch] : entities) {
                if (s.compare(i, std::char_traits<char>::length(entity), entity) == 0) {
                    out += ch;
                    i += std::char_traits<char>::length(entity) - 1;
                    replaced = true;
                    break;
                }
            }
        }
        if (!replaced) out += s[i];
    }
    return out;
}

// Value of attribute `name` in the start tag `tag` (both quote styles), or "".
inline std::string attribute(const std::string& tag, const std::string& name)
{
    std::size_t pos = 0;
    while ((pos = tag.find(name + "=", pos)) != std::string::npos) {
        const bool atBoundary = pos > 0 && std::isspace(static_cast<unsigned char>(tag[pos - 1]));
        const std::size_t q = pos + name.size() + 1;
        if (atBoundary && q < tag.size() && (tag[q] == '"' || tag[q] == '\'')) {
            const auto close = tag.find(tag[q], q + 1);
            if (close == std::string::npos) return "";
            return xmlUnescape(tag.substr(q + 1, close - q - 1));
        }
        pos += name.size();
    }
    return "";
}

} // namespace detail

// Reads the copy of modelDescription.xml in the resources folder (buildtools/pythonfmu_export.py puts it
// there: importers need not extract the FMU's own one, fmpy does not); nullopt (and `why`) if unreadable.
inline std::optional<ModelDescription> readModelDescription(const std::string& resources, std::string& why)
{
    const std::string file = resources + "/modelDescription.xml";
    std::ifstream in(file, std::ios::binary);
    if (!in) {
        why = "cannot read " + file;
        return std::nullopt;
    }
    std::stringstream buffer;
    buffer << in.rdbuf();
    const std::string xml = buffer.str();
    ModelDescription md;
    const auto root = xml.find("<fmiModelDescription");
    if (root == std::string::npos) {
        why = file + " has no fmiModelDescription element";
        return std::nullopt;
    }
    md.guid = detail::attribute(xml.substr(root, xml.find('>', root) - root), "guid");
    std::size_t pos = 0;
    while ((pos = xml.find("<ScalarVariable", pos)) != std::string::npos) {
        const auto tagEnd = xml.find('>', pos);
        if (tagEnd == std::string::npos) break;
        const std::string tag = xml.substr(pos, tagEnd - pos);
        VariableInfo v;
        v.name = detail::attribute(tag, "name");
        v.causality = detail::attribute(tag, "causality");
        v.variability = detail::attribute(tag, "variability");
        if (v.causality.empty()) v.causality = "local";
        if (v.variability.empty()) v.variability = "continuous";
        const auto typeStart = xml.find('<', tagEnd);
        if (typeStart == std::string::npos) break;
        const auto typeEnd = xml.find_first_of(" \t\r\n/>", typeStart + 1);
        v.type = xml.substr(typeStart + 1, typeEnd - typeStart - 1);
        const std::string vr = detail::attribute(tag, "valueReference");
        try {
            md.variables[static_cast<unsigned int>(std::stoul(vr))][v.type] = v;
        } catch (const std::exception&) {
            why = file + ": variable '" + v.name + "' has no valid valueReference";
            return std::nullopt;
        }
        pos = tagEnd;
    }
    return md;
}

} // namespace pythonfmu

#endif // PYTHONFMU_MODELDESCRIPTION_HPP
