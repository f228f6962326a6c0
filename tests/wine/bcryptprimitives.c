/* TEST ONLY, never packaged: a stand-in for Windows' bcryptprimitives.dll, which Wine 8
 * lacks. Rust's std (the FMUs' DLLs, the test executables) imports ProcessPrng from it
 * for HashMap seeds; real Windows 10 and later has the DLL. This one fills the buffer
 * from RtlGenRandom (advapi32's SystemFunction036), which Wine provides. */
#include <windows.h>

BOOLEAN WINAPI SystemFunction036(PVOID buffer, ULONG length);

BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T len) {
    while (len > 0) {
        ULONG n = len > 0x10000000 ? 0x10000000 : (ULONG)len;
        if (!SystemFunction036(data, n))
            return FALSE;
        data += n;
        len -= n;
    }
    return TRUE;
}
