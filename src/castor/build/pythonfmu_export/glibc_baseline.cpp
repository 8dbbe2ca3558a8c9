// castor's own part of the export layer (not upstream's, not a patch): what lets the layer, with
// libstdc++ linked statically, load on glibc 2.17 (the manylinux2014 baseline; docs/tooling.md).
//
// libstdc++.a was compiled against this machine's glibc, and a few of its objects refer to
// symbols that newer glibc releases added. The builder links with --wrap for each of them, so
// those references land here, and these call the version glibc 2.17 already had (glibc keeps old
// versions for old binaries: the same function, bound by symbol version). The versions named are
// x86-64's (GLIBC_2.2.5 is its first); castor builds the layer on linux64 only (platform_folder).
#include <pthread.h>
#include <sys/stat.h>

extern "C" {

// glibc 2.32 added this flag, which libstdc++ reads to skip atomic reference counts in a
// process with one thread. Defined here, hidden, and always 0: the counts are always atomic.
__attribute__((visibility("hidden"))) char __libc_single_threaded = 0;

// glibc 2.34 moved the pthread functions into libc.so.6 under new versions; 2.2.5 is the
// version they had in libpthread.so.0 before (which the layer therefore also lists as NEEDED).
int castor_pthread_create_2_2_5(pthread_t *, const pthread_attr_t *, void *(*)(void *), void *);
int castor_pthread_join_2_2_5(pthread_t, void **);
int castor_pthread_once_2_2_5(pthread_once_t *, void (*)(void));
__asm__(".symver castor_pthread_create_2_2_5, pthread_create@GLIBC_2.2.5");
__asm__(".symver castor_pthread_join_2_2_5, pthread_join@GLIBC_2.2.5");
__asm__(".symver castor_pthread_once_2_2_5, pthread_once@GLIBC_2.2.5");

__attribute__((visibility("hidden"))) int __wrap_pthread_create(pthread_t *thread, const pthread_attr_t *attr,
                                                                 void *(*start)(void *), void *arg)
{
    return castor_pthread_create_2_2_5(thread, attr, start, arg);
}

__attribute__((visibility("hidden"))) int __wrap_pthread_join(pthread_t thread, void **result)
{
    return castor_pthread_join_2_2_5(thread, result);
}

__attribute__((visibility("hidden"))) int __wrap_pthread_once(pthread_once_t *once, void (*init)(void))
{
    return castor_pthread_once_2_2_5(once, init);
}

// glibc 2.33 made fstat64 a function; before, <sys/stat.h> turned it into __fxstat64 with the
// structure's version (1 on x86-64), which glibc still exports.
int castor_fxstat64_2_2_5(int, int, struct stat64 *);
__asm__(".symver castor_fxstat64_2_2_5, __fxstat64@GLIBC_2.2.5");

__attribute__((visibility("hidden"))) int __wrap_fstat64(int fd, struct stat64 *buf)
{
    return castor_fxstat64_2_2_5(1, fd, buf);
}

}
