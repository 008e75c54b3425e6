// The name and default fault of one plugin built from toy_task.cpp (tests/plugins/CMakeLists.txt
// compiles toy_task.cpp once and links it with this file, compiled per plugin with TOY_NAME,
// TOY_FAULT and TOY_FAULT_ON; without them it is the plain "toy").
#ifndef TOY_NAME
#define TOY_NAME "toy"
#define TOY_FAULT "none"
#define TOY_FAULT_ON "x"
#endif

namespace toy {
extern const char* const kName;
extern const char* const kFault;
extern const char* const kFaultOn;
const char* const kName = TOY_NAME;
const char* const kFault = TOY_FAULT;
const char* const kFaultOn = TOY_FAULT_ON;
}  // namespace toy
