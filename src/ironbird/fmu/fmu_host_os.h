/* The operating-system part of the FMI test hosts (fmi2_host.c, fmi3_host.c): loading the FMU's
 * shared library and a monotonic clock, for Linux (dlopen, clock_gettime) and Windows
 * (LoadLibrary, QueryPerformanceCounter; the host built with MinGW-w64 and run under Wine). */
#ifndef IRONBIRD_FMU_HOST_OS_H
#define IRONBIRD_FMU_HOST_OS_H
#ifndef _WIN32
#define _POSIX_C_SOURCE 200809L
#endif
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#include <windows.h>
typedef HMODULE ib_lib;
static ib_lib lib_open(const char *path)
{
    ib_lib lib = LoadLibraryA(path);
    if (lib == NULL) {
        fprintf(stderr, "LoadLibrary %s: error %lu\n", path, (unsigned long)GetLastError());
        exit(1);
    }
    return lib;
}
static void *lib_sym(ib_lib lib, const char *name) { return (void *)GetProcAddress(lib, name); }
static void lib_close(ib_lib lib) { FreeLibrary(lib); }
static double now_ns(void)
{
    LARGE_INTEGER f, c;
    QueryPerformanceFrequency(&f);
    QueryPerformanceCounter(&c);
    return (double)c.QuadPart * 1e9 / (double)f.QuadPart;
}
#else
#include <dlfcn.h>
#include <time.h>
typedef void *ib_lib;
static ib_lib lib_open(const char *path)
{
    ib_lib lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        exit(1);
    }
    return lib;
}
static void *lib_sym(ib_lib lib, const char *name) { return dlsym(lib, name); }
static void lib_close(ib_lib lib) { dlclose(lib); }
static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1e9 + ts.tv_nsec;
}
#endif

static void *sym(ib_lib lib, const char *name)
{
    void *p = lib_sym(lib, name);
    if (p == NULL) {
        fprintf(stderr, "missing symbol %s\n", name);
        exit(1);
    }
    return p;
}

/* the position command of the bench and trace runs: a 0.5 mm square wave, 1 Hz at 2 ms steps */
#define TRACE_COMMAND(k) ((((k) / 250) % 2) ? 0.0005 : -0.0005)
#endif
