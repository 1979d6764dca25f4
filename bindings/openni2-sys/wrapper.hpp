// What bindgen reads: the OpenNI2 C API, parsed as C++ (OniCTypes.h uses C++-only
// typedefs such as `typedef _OniDevice* OniDeviceHandle;`).
#include <OniCAPI.h>
// For the layout of openni::Device only (see build.rs).
#include <OpenNI.h>

// ONI_API_VERSION expands to the function-like macro ONI_CREATE_API_VERSION(major, minor),
// which bindgen does not evaluate. A constant initialised from it is evaluated by clang
// and emitted as a Rust `const`, so the value always comes from the installed headers.
static const int MOODCAST_ONI_API_VERSION = ONI_API_VERSION;
