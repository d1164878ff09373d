/* TEST ONLY, never shipped: a stand-in for Windows' bcryptprimitives.dll, which wine 8 lacks.
 * Rust's standard library (>= 1.78) imports ProcessPrng from it (on Windows 10 and later the
 * system DLL provides it). Here it forwards to RtlGenRandom (advapi32's SystemFunction036),
 * which wine has. Built by tests/python/test_platforms.py into target/wine-test/ and put on
 * WINEPATH only for the tests. */
#include <windows.h>

BOOLEAN WINAPI SystemFunction036(PVOID buffer, ULONG length);

__declspec(dllexport) BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T length) {
    while (length > 0) {
        ULONG chunk = length > 0x10000000 ? 0x10000000 : (ULONG)length;
        if (!SystemFunction036(data, chunk)) return FALSE;
        data += chunk;
        length -= chunk;
    }
    return TRUE;
}
