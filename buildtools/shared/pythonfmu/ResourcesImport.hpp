// Ours, shared by both export libraries (see buildtools/README.md): the slave module's import.
#ifndef PYTHONFMU_RESOURCESIMPORT_HPP
#define PYTHONFMU_RESOURCESIMPORT_HPP

#include <Python.h>

#include <string>

namespace pythonfmu
{

// The slave module, imported with the resources folder first on sys.path only for that import: the host's
// sys.path stays as it was (the FMU's modules have names of their own, so nothing later looks there).
// New reference, or nullptr with the Python error set.
inline PyObject* importFromResources(const std::string& resources, const std::string& moduleName)
{
    PyObject* sysPath = PySys_GetObject("path"); // borrowed
    PyObject* entry = PyUnicode_FromString(resources.c_str());
    if (sysPath == nullptr || entry == nullptr || PyList_Insert(sysPath, 0, entry) != 0) {
        Py_XDECREF(entry);
        return nullptr;
    }
    PyObject* pModule = PyImport_ImportModule(moduleName.c_str());
    PyObject *type, *value, *traceback;
    PyErr_Fetch(&type, &value, &traceback);
    for (Py_ssize_t i = 0; i < PyList_Size(sysPath); ++i) {
        if (PyList_GetItem(sysPath, i) == entry) { // by identity: the import may have moved it
            PySequence_DelItem(sysPath, i);
            break;
        }
    }
    PyErr_Restore(type, value, traceback);
    Py_DECREF(entry);
    return pModule;
}

} // namespace pythonfmu

#endif
