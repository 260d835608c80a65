/* Test-only stand-in for bcryptprimitives.dll, which Wine 8.0 lacks (Windows 10 and later
   ship it). Rust's std imports its ProcessPrng (for HashMap seeds); Windows documents that
   ProcessPrng always succeeds. Here it forwards to RtlGenRandom (advapi32). The tests put
   it beside smafmu.exe; it is never shipped in an .fmu. */
#include <windows.h>

BOOLEAN WINAPI SystemFunction036(PVOID buf, ULONG len); /* RtlGenRandom */

BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T len) {
    while (len) {
        ULONG n = len > 0x40000000 ? 0x40000000 : (ULONG)len;
        if (!SystemFunction036(data, n)) return FALSE;
        data += n;
        len -= n;
    }
    return TRUE;
}

BOOL WINAPI DllMain(HINSTANCE h, DWORD reason, LPVOID reserved) {
    (void)h;
    (void)reason;
    (void)reserved;
    return TRUE;
}
