/*
 * A stand-in libpython for the status shim's Python finder (tests/fmu/test_native_shim.py):
 * python3XY.dll / python3.dll under wine and a libpython .so natively, with the three functions
 * the finder calls before pythonfmu's Py_Initialize. Py_SetProgramName writes the name it got
 * to the file $FS_STANDIN_LOG, so a test sees which executable the interpreter would start as.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <wchar.h>
#ifdef _WIN32
#define EXPORT __declspec(dllexport)
#else
#define EXPORT __attribute__((visibility("default")))
#endif

EXPORT int Py_IsInitialized(void) { return 0; }

EXPORT wchar_t* Py_DecodeLocale(const char* s, size_t* size) {
    size_t n = strlen(s) + 1;
    wchar_t* w = (wchar_t*)malloc(n * sizeof(wchar_t));
    if (!w) return NULL;
    for (size_t i = 0; i < n; i++) w[i] = (wchar_t)(unsigned char)s[i];  /* ASCII paths */
    if (size) *size = n - 1;
    return w;
}

EXPORT void Py_SetProgramName(const wchar_t* name) {
    const char* path = getenv("FS_STANDIN_LOG");
    if (!path || !name) return;
    FILE* f = fopen(path, "w");
    if (!f) return;
    for (const wchar_t* p = name; *p; p++) fputc((int)(*p & 0x7f), f);
    fclose(f);
}
