// Linked into every executable of the sanitizer builds only (top-level CMakeLists.txt).
// LeakSanitizer symbolises a leak's stack when the process exits; by then the Vulkan loader has
// dlclose'd the driver and the layers (vkDestroyInstance), so their frames read "<unknown
// module>", no suppression in lsan.supp can match them, and an address may even be named after a
// library mapped there later. With dlclose a no-op, every library stays mapped to the end and each
// leak names the library it comes from.
extern "C" int dlclose(void*) { return 0; }
