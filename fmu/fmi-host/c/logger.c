/* The fmi2CallbackLogger of the project's FMI host (modelfree-fmi-host).
 *
 * fmi2CallbackLogger is variadic (printf-like), which stable Rust cannot define, so the
 * callback is this C function: it formats the message with vsnprintf and hands the result to
 * the Rust recorder through the sink that the host passes as componentEnvironment.
 * It records the format string too, so that a test can check the FMU never uses a
 * message as a format. */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void (*rel_record_fn)(void *ctx, const char *instance, int status,
                              const char *category, const char *format,
                              const char *message);

typedef struct {
    void *ctx;
    rel_record_fn record;
} rel_sink;

void fmi_host_logger(void *env, const char *instance, int status,
                        const char *category, const char *format, ...) {
    rel_sink *sink = (rel_sink *)env;
    char small[512];
    char *buf = small;
    va_list ap;
    int n;
    if (sink == NULL || sink->record == NULL) {
        return;
    }
    if (format == NULL) {
        sink->record(sink->ctx, instance, status, category, NULL, NULL);
        return;
    }
    va_start(ap, format);
    n = vsnprintf(small, sizeof small, format, ap);
    va_end(ap);
    if (n < 0) {
        sink->record(sink->ctx, instance, status, category, format, NULL);
        return;
    }
    if ((size_t)n >= sizeof small) {
        buf = (char *)malloc((size_t)n + 1);
        if (buf == NULL) {
            sink->record(sink->ctx, instance, status, category, format, small);
            return;
        }
        va_start(ap, format);
        vsnprintf(buf, (size_t)n + 1, format, ap);
        va_end(ap);
    }
    sink->record(sink->ctx, instance, status, category, format, buf);
    if (buf != small) {
        free(buf);
    }
}
