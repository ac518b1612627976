//! The runtime of ehac's FMI 2.0 Co-Simulation FMUs, built as the shared library
//! `ehac fmu` puts in `binaries/linux64/`: `ffi` is the C API (`fmi2*`), each
//! call checked and turned into a call on an [`instance::Instance`], which
//! compiles the model from the FMU's `resources/` at instantiation and runs it
//! with `ehac::Simulation`, the event loop of every ehac run.

#[allow(unsafe_code)]
mod ffi;
#[allow(unsafe_code)]
mod instance;
