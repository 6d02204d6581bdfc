#ifndef PYTHONFMU_FASTREALS_HPP
#define PYTHONFMU_FASTREALS_HPP

// fmi2GetReal / fmi2SetReal (and FMI 3.0's fmi3GetFloat64 / fmi3SetFloat64: the FMI 3.0 export library includes
// this file too) without a Python call, for the variables a slave publishes.
//
// A slave may set the attribute _fmi_fast_reals to a tuple (outputs, output_slot, inputs, input_slot,
// input_bounds) of numpy arrays: outputs (float64) holds the current values of its Real outputs, inputs
// (float64) those of its Real inputs, output_slot and input_slot (int32, indexed by value reference) give each
// variable's position in them (-1: not there), and input_bounds (float64, inputs x 2) the [min, max] a value
// set must lie in. The slave keeps its values in these arrays (updated in place, once per step), so reading
// them is reading the slave. getReal of published variables copies from the arrays; setReal of published
// inputs with every value within its bounds writes into them. Any other request (another variable, a value
// out of range or not finite) goes to Python as before, which answers it or reports the error.
//
// The buffers are held (PyObject_GetBuffer) from attach() to release(), so the arrays stay alive and in place;
// both need the GIL. get() and set() do not: the FMI host serializes the calls on one instance, and Python
// touches the arrays only inside such calls (doStep, setFMUstate, reset).

#include <Python.h>

#include <cstddef>
#include <cstdint>

namespace pythonfmu
{

class FastReals
{
public:
    FastReals() = default;
    FastReals(const FastReals&) = delete;
    FastReals& operator=(const FastReals&) = delete;

    // Take the published arrays of instance (GIL held); inactive if it publishes none or they do not fit.
    void attach(PyObject* instance)
    {
        release();
        PyObject* published = PyObject_GetAttrString(instance, "_fmi_fast_reals");
        if (published == nullptr) {
            PyErr_Clear();
            return;
        }
        bool ok = PyTuple_Check(published) && PyTuple_Size(published) == N_VIEWS;
        for (int i = 0; ok && i < N_VIEWS; i++) {
            ok = PyObject_GetBuffer(PyTuple_GetItem(published, i), &views_[i], PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) == 0;
            held_ = i + (ok ? 1 : 0);
        }
        Py_DECREF(published);
        if (!ok || !shapes_fit()) {
            PyErr_Clear();
            release();
            return;
        }
        outputs_ = static_cast<double*>(views_[OUTPUTS].buf);
        n_outputs_ = static_cast<std::size_t>(views_[OUTPUTS].len) / sizeof(double);
        output_slot_ = static_cast<const std::int32_t*>(views_[OUTPUT_SLOT].buf);
        n_output_slot_ = static_cast<std::size_t>(views_[OUTPUT_SLOT].len) / sizeof(std::int32_t);
        inputs_ = static_cast<double*>(views_[INPUTS].buf);
        n_inputs_ = static_cast<std::size_t>(views_[INPUTS].len) / sizeof(double);
        input_slot_ = static_cast<const std::int32_t*>(views_[INPUT_SLOT].buf);
        n_input_slot_ = static_cast<std::size_t>(views_[INPUT_SLOT].len) / sizeof(std::int32_t);
        bounds_ = static_cast<const double*>(views_[INPUT_BOUNDS].buf);
    }

    // Let the arrays go (GIL held).
    void release()
    {
        for (int i = 0; i < held_; i++) PyBuffer_Release(&views_[i]);
        held_ = 0;
        outputs_ = inputs_ = nullptr;
    }

    ~FastReals() { /* release() needs the GIL: the owner calls it */ }

    // Copy the values of vr into values; false (nothing promised) if one of them is not published.
    // ValueReference: fmi2ValueReference or fmi3ValueReference (both unsigned 32-bit).
    template<typename ValueReference>
    bool get(const ValueReference* vr, std::size_t nvr, double* values) const
    {
        if (outputs_ == nullptr) return false;
        for (std::size_t i = 0; i < nvr; i++) {
            const std::int32_t k = vr[i] < n_output_slot_ ? output_slot_[vr[i]] : -1;
            if (k >= 0 && static_cast<std::size_t>(k) < n_outputs_) {
                values[i] = outputs_[k];
                continue;
            }
            const std::int32_t j = vr[i] < n_input_slot_ ? input_slot_[vr[i]] : -1;
            if (j < 0 || static_cast<std::size_t>(j) >= n_inputs_) return false;
            values[i] = inputs_[j];
        }
        return true;
    }

    // Write values into the inputs vr; false (nothing written) unless every vr is a published input and
    // every value lies within its bounds (NaN never does).
    template<typename ValueReference>
    bool set(const ValueReference* vr, std::size_t nvr, const double* values)
    {
        if (inputs_ == nullptr) return false;
        for (std::size_t i = 0; i < nvr; i++) {
            const std::int32_t j = vr[i] < n_input_slot_ ? input_slot_[vr[i]] : -1;
            if (j < 0 || static_cast<std::size_t>(j) >= n_inputs_) return false;
            if (!(values[i] >= bounds_[2 * j] && values[i] <= bounds_[2 * j + 1])) return false;
        }
        for (std::size_t i = 0; i < nvr; i++) inputs_[input_slot_[vr[i]]] = values[i];
        return true;
    }

private:
    enum { OUTPUTS, OUTPUT_SLOT, INPUTS, INPUT_SLOT, INPUT_BOUNDS, N_VIEWS };

    bool is(int i, char format, std::size_t item) const
    {
        const Py_buffer& v = views_[i];
        return v.ndim >= 1 && v.itemsize == static_cast<Py_ssize_t>(item) && v.format != nullptr &&
            (v.format[0] == format || ((v.format[0] == '<' || v.format[0] == '=') && v.format[1] == format));
    }

    bool shapes_fit() const
    {
        const bool types = is(OUTPUTS, 'd', 8) && is(OUTPUT_SLOT, 'i', 4) && is(INPUTS, 'd', 8) &&
            is(INPUT_SLOT, 'i', 4) && is(INPUT_BOUNDS, 'd', 8);
        return types && views_[INPUT_BOUNDS].len == 2 * views_[INPUTS].len;
    }

    Py_buffer views_[N_VIEWS] = {};
    int held_ = 0;
    double* outputs_ = nullptr;
    std::size_t n_outputs_ = 0;
    const std::int32_t* output_slot_ = nullptr;
    std::size_t n_output_slot_ = 0;
    double* inputs_ = nullptr;
    std::size_t n_inputs_ = 0;
    const std::int32_t* input_slot_ = nullptr;
    std::size_t n_input_slot_ = 0;
    const double* bounds_ = nullptr;
};

} // namespace pythonfmu

#endif // PYTHONFMU_FASTREALS_HPP
