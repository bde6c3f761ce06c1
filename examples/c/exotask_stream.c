/* Run an exotask model from C through onnxruntime's C API, one sample at a time, as a control loop would.
 *
 *   cc -O2 -std=c11 exotask_stream.c -I"$ORT_INCLUDE_DIR" -L"$ORT_LIB_DIR" -lonnxruntime -lm -o exotask_stream
 *   ./exotask_stream model.onnx < samples.csv
 *
 * Input, one sample per line (commas or blanks between numbers; lines before the first sample that are not
 * numbers, like a CSV header, are skipped):
 *   acc_x acc_y acc_z gyro_x gyro_y gyro_z          each sample the next one of the model's grid
 *   t acc_x acc_y acc_z gyro_x gyro_y gyro_z        with its time stamp in seconds
 * in the sensor's own axes and units (the export's frame matrices map them into the model's frame).
 *
 * Output, on stdout: a header, then one line per sample once a full window has arrived: the sample's line number
 * (from 0, counting sample lines only), each task's decoded output (a regression's values; a classification's
 * class and that class's probability) and window_ok (1: the window holds only received, finite samples).
 * On stderr at the end: how many samples were received, lost, filled, masked and dropped.
 *
 * Everything the program needs comes from the model's own metadata (exotask export writes it as plain strings:
 * exotask.input, exotask.rate_hz, exotask.window_samples, exotask.channels, exotask.tasks, exotask.classes.<task>,
 * exotask.frame), and it follows exotask.stream.StreamPredictor sample for sample:
 *   - a ring buffer holding each sample twice, so the newest window is one contiguous block (no copy; one input
 *     tensor per ring position is made once, so a model run is a pointer swap), outputs written into buffers
 *     made once;
 *   - a NaN or infinite value is replaced by the channel's last finite one and window_ok is 0 while it lies in
 *     the window;
 *   - with time stamps: a sample is put on the model's grid at round((t - t0) * rate); a gap of up to 0.2 s is
 *     filled linearly, a longer one too but window_ok stays 0 until a full window has passed after it; a time
 *     stamp that repeats or goes back, or a second sample for one grid slot, is dropped and counted; a stream
 *     whose rate (the median interval of its first window) is more than 5 % off the model's is refused.
 * A line that is not 6 or 7 numbers is dropped and counted: bad input never stops the loop.
 */
#define _POSIX_C_SOURCE 200809L /* strtok_r, strdup */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <onnxruntime_c_api.h>

#define MAX_FILL_S 0.2      /* gaps up to this long are filled, as the offline reader does */
#define RATE_TOLERANCE 0.05 /* a stream's rate may differ from the model's by this fraction */
#define MAX_TASKS 16
#define MAX_CLASSES 64
#define MAX_VALUES 64
#define CH 6

static const OrtApi *ort;

static void check(OrtStatus *status) {
    if (status != NULL) {
        fprintf(stderr, "error: %s\n", ort->GetErrorMessage(status));
        ort->ReleaseStatus(status);
        exit(1);
    }
}

static void fail(const char *model, const char *what) {
    fprintf(stderr, "error: %s: %s\n", model, what);
    exit(2);
}

typedef struct {
    char name[128];
    int n_classes;            /* 0: a regression */
    char *classes[MAX_CLASSES];
    size_t n_values;          /* values per sample of its decoded output */
    float *values;            /* written by each run */
    OrtValue *value;
} Task;

/* the model's state between samples: the ring buffer, the last finite sample, the clock */
typedef struct {
    int64_t n;                /* window length in samples */
    double rate;
    float *ring;              /* 2 n samples */
    float last[CH];
    int64_t pos, seen, since_bad;
    /* the clock (time-stamped input only) */
    int started;
    double t0, t_last;
    long long k_last;
    float x_last[CH];
    long long max_fill;
    double *stamps;           /* time stamps until the first window, for the rate check */
    int64_t n_stamps, cap_stamps;
    int rate_checked;
    long long received, lost, filled, masked, dropped;
} Stream;

/* a metadata string of the model (NULL when absent) */
static char *lookup(OrtModelMetadata *meta, OrtAllocator *alloc, const char *key) {
    char *value = NULL;
    check(ort->ModelMetadataLookupCustomMetadataMap(meta, alloc, key, &value));
    return value;
}

static void push(Stream *s, const float *sample) {
    float x[CH];
    int bad = 0;
    for (int c = 0; c < CH; c++) {
        x[c] = isfinite(sample[c]) ? sample[c] : s->last[c];
        bad |= !isfinite(sample[c]);
    }
    s->since_bad = bad ? 0 : s->since_bad + 1;
    memcpy(s->last, x, sizeof x);
    memcpy(s->ring + s->pos * CH, x, sizeof x);
    memcpy(s->ring + (s->pos + s->n) * CH, x, sizeof x);
    s->pos = (s->pos + 1) % s->n;
    s->seen++;
}

static int compare(const void *a, const void *b) {
    double d = *(const double *)a - *(const double *)b;
    return (d > 0) - (d < 0);
}

/* at the first window: the stream's rate (its median interval) against the model's; 0 when refused */
static int rate_ok(Stream *s, double *measured) {
    if (s->rate_checked || s->n_stamps < 3) return 1;
    s->rate_checked = 1;
    int64_t m = s->n_stamps - 1;
    double *dt = malloc((size_t)m * sizeof(double));
    for (int64_t i = 0; i < m; i++) dt[i] = s->stamps[i + 1] - s->stamps[i];
    qsort(dt, (size_t)m, sizeof(double), compare);
    double median = m % 2 ? dt[m / 2] : 0.5 * (dt[m / 2 - 1] + dt[m / 2]);
    free(dt);
    *measured = 1.0 / median;
    return fabs(*measured / s->rate - 1.0) <= RATE_TOLERANCE;
}

/* a time-stamped sample onto the model's grid: 1 when it pushed samples, 0 when it was dropped */
static int64_t step(Stream *s, const float *x, double t) {
    if (!isfinite(t) || (s->started && t <= s->t_last)) {
        s->dropped++;
        return 0;
    }
    s->received++;
    if (!s->rate_checked && s->n_stamps < s->cap_stamps) s->stamps[s->n_stamps++] = t;
    if (!s->started) {
        s->started = 1;
        s->t0 = s->t_last = t;
        s->k_last = 0;
        memcpy(s->x_last, x, sizeof s->x_last);
        push(s, x);
        return 1;
    }
    long long k = llrint((t - s->t0) * s->rate);
    if (k <= s->k_last) { /* a second sample for one grid slot */
        s->dropped++;
        return 0;
    }
    long long gap = k - s->k_last - 1;
    long long first = gap + 1 - s->n > 1 ? gap + 1 - s->n : 1; /* older ones would leave the window anyway */
    for (long long i = first; i <= gap; i++) {
        double w = (double)i / (double)(gap + 1);
        float filled[CH];
        for (int c = 0; c < CH; c++) filled[c] = (float)((double)s->x_last[c] * (1 - w) + (double)x[c] * w);
        push(s, filled);
    }
    push(s, x);
    s->lost += gap;
    if (gap > s->max_fill) {
        s->masked += gap;
        if (s->since_bad > 1) s->since_bad = 1; /* the sample itself is real, the gap before it is not */
    } else {
        s->filled += gap;
    }
    s->t_last = t;
    s->k_last = k;
    memcpy(s->x_last, x, sizeof s->x_last);
    return 1;
}

/* up to 7 numbers of one line; -1 when the line holds something that is not a number */
static int numbers(char *line, double *v) {
    int k = 0;
    char *p = line;
    for (;;) {
        while (*p == ' ' || *p == '\t' || *p == ',' || *p == '\r' || *p == '\n') p++;
        if (*p == '\0') return k;
        char *end;
        double x = strtod(p, &end);
        if (end == p) return -1;
        if (k == 7) return 8;
        v[k++] = x;
        p = end;
    }
}

int main(int argc, char **argv) {
    if (argc != 2) {
        fprintf(stderr, "usage: %s model.onnx < samples.csv\n", argv[0]);
        return 2;
    }
    const char *path = argv[1];
    ort = OrtGetApiBase()->GetApi(ORT_API_VERSION);
    if (ort == NULL) {
        fprintf(stderr, "error: this onnxruntime library is older than the header (API %d)\n", ORT_API_VERSION);
        return 1;
    }

    OrtEnv *env;
    OrtSessionOptions *options;
    OrtSession *session;
    check(ort->CreateEnv(ORT_LOGGING_LEVEL_WARNING, "exotask", &env));
    check(ort->CreateSessionOptions(&options));
    check(ort->SetIntraOpNumThreads(options, 1)); /* predictable latency beside the control loop */
    check(ort->SetInterOpNumThreads(options, 1));
    check(ort->SetSessionExecutionMode(options, ORT_SEQUENTIAL));
    OrtStatus *opened = ort->CreateSession(env, path, options, &session);
    if (opened != NULL) {
        fprintf(stderr, "error: %s: not an ONNX model onnxruntime can load (%s)\n", path, ort->GetErrorMessage(opened));
        return 2;
    }

    /* what the model is, from its metadata */
    OrtAllocator *alloc;
    OrtModelMetadata *meta;
    check(ort->GetAllocatorWithDefaultOptions(&alloc));
    check(ort->SessionGetModelMetadata(session, &meta));
    char *input = lookup(meta, alloc, "exotask.input");
    char *rate_s = lookup(meta, alloc, "exotask.rate_hz");
    char *window_s = lookup(meta, alloc, "exotask.window_samples");
    char *channels_s = lookup(meta, alloc, "exotask.channels");
    char *tasks_s = lookup(meta, alloc, "exotask.tasks");
    char *frame_s = lookup(meta, alloc, "exotask.frame");
    if (!input || !rate_s || !window_s || !channels_s || !tasks_s || !frame_s)
        fail(path, "an ONNX model without exotask's metadata (exotask.input, exotask.rate_hz, ...);"
                   " export one with `exotask export`");
    if (atoi(channels_s) != CH) fail(path, "the model does not take 6 channels per sample");

    Stream s = {0};
    s.rate = strtod(rate_s, NULL);
    s.n = atoll(window_s);
    if (!(s.rate > 0) || s.n < 1) fail(path, "exotask.rate_hz or exotask.window_samples is not a positive number");
    s.max_fill = llrint(MAX_FILL_S * s.rate);
    s.since_bad = s.n;
    s.ring = calloc((size_t)(2 * s.n * CH), sizeof(float));
    s.cap_stamps = s.n + 1;
    s.stamps = malloc((size_t)s.cap_stamps * sizeof(double));

    /* the frame: sample' = A · sample for acc and gyro (skipped when both are the identity) */
    float frame[2][3][3];
    int identity = 1;
    {
        char *p = frame_s;
        for (int i = 0; i < 18; i++) {
            char *end;
            double v = strtod(p, &end);
            if (end == p) fail(path, "exotask.frame does not hold 18 numbers");
            frame[i / 9][(i / 3) % 3][i % 3] = (float)v;
            identity &= v == (((i / 3) % 3) == i % 3 ? 1.0 : 0.0);
            p = end;
        }
    }

    /* the tasks: decoded outputs, class names, and an output buffer for each, made once */
    Task tasks[MAX_TASKS];
    int n_tasks = 0;
    const char *output_names[MAX_TASKS];
    OrtValue *outputs[MAX_TASKS];
    size_t n_outputs;
    check(ort->SessionGetOutputCount(session, &n_outputs));
    OrtMemoryInfo *memory;
    check(ort->CreateCpuMemoryInfo(OrtArenaAllocator, OrtMemTypeDefault, &memory));
    char *tasks_at;
    for (char *name = strtok_r(tasks_s, " ", &tasks_at); name != NULL; name = strtok_r(NULL, " ", &tasks_at)) {
        if (n_tasks == MAX_TASKS) fail(path, "more tasks than this program holds (MAX_TASKS)");
        Task *task = &tasks[n_tasks];
        memset(task, 0, sizeof *task);
        snprintf(task->name, sizeof task->name, "%s", name);
        char key[160];
        snprintf(key, sizeof key, "exotask.classes.%s", name);
        char *classes = lookup(meta, alloc, key);
        if (classes != NULL) {
            char *at;
            for (char *c = strtok_r(classes, ",", &at); c != NULL && task->n_classes < MAX_CLASSES;
                 c = strtok_r(NULL, ",", &at))
                task->classes[task->n_classes++] = strdup(c);
            check(ort->AllocatorFree(alloc, classes));
        }
        /* the output's shape (batch first), to allocate its buffer */
        int64_t dims[8];
        size_t n_dims = 0;
        for (size_t o = 0; o < n_outputs; o++) {
            char *out_name;
            check(ort->SessionGetOutputName(session, o, alloc, &out_name));
            int same = strcmp(out_name, name) == 0;
            check(ort->AllocatorFree(alloc, out_name));
            if (!same) continue;
            OrtTypeInfo *info;
            const OrtTensorTypeAndShapeInfo *tensor;
            check(ort->SessionGetOutputTypeInfo(session, o, &info));
            check(ort->CastTypeInfoToTensorInfo(info, &tensor));
            check(ort->GetDimensionsCount(tensor, &n_dims));
            if (n_dims > 8) fail(path, "an output with more than 8 dimensions");
            check(ort->GetDimensions(tensor, dims, n_dims));
            ort->ReleaseTypeInfo(info);
        }
        if (n_dims == 0) fail(path, "a task in exotask.tasks has no output of its name");
        dims[0] = 1;
        task->n_values = 1;
        for (size_t d = 1; d < n_dims; d++) task->n_values *= (size_t)(dims[d] > 0 ? dims[d] : 1);
        if (task->n_values > MAX_VALUES) fail(path, "an output with more values than this program holds");
        if (task->n_classes && task->n_values != (size_t)task->n_classes)
            fail(path, "a classification output whose size is not its number of classes");
        task->values = calloc(task->n_values, sizeof(float));
        for (size_t d = 1; d < n_dims; d++) dims[d] = dims[d] > 0 ? dims[d] : 1;
        check(ort->CreateTensorWithDataAsOrtValue(memory, task->values, task->n_values * sizeof(float), dims, n_dims,
                                                  ONNX_TENSOR_ELEMENT_DATA_TYPE_FLOAT, &task->value));
        output_names[n_tasks] = task->name;
        outputs[n_tasks] = task->value;
        n_tasks++;
    }

    /* one input tensor per ring position, each a view of the ring: a model run binds the newest window */
    const int64_t shape[3] = {1, s.n, CH};
    OrtValue **inputs = malloc((size_t)s.n * sizeof(OrtValue *));
    for (int64_t p = 0; p < s.n; p++)
        check(ort->CreateTensorWithDataAsOrtValue(memory, s.ring + p * CH, (size_t)(s.n * CH) * sizeof(float), shape, 3,
                                                  ONNX_TENSOR_ELEMENT_DATA_TYPE_FLOAT, &inputs[p]));
    const char *input_names[] = {input};

    printf("sample");
    for (int k = 0; k < n_tasks; k++) {
        if (tasks[k].n_classes) printf("\t%s\t%s_p", tasks[k].name, tasks[k].name);
        else printf("\t%s", tasks[k].name);
    }
    printf("\twindow_ok\n");

    char line[4096];
    long long index = -1;
    int have_output = 0;
    long long bad_lines = 0;
    while (fgets(line, sizeof line, stdin) != NULL) {
        double v[8];
        int k = numbers(line, v);
        if (k == 0 || (k == -1 && index < 0)) continue; /* blank, or a header before the first sample */
        index++;
        if (k != CH && k != CH + 1) { /* a sample line we cannot read: dropped, counted */
            bad_lines++;
            s.dropped++;
            continue;
        }
        float raw[CH], x[CH];
        for (int c = 0; c < CH; c++) raw[c] = (float)v[k - CH + c];
        if (identity) {
            memcpy(x, raw, sizeof x);
        } else {
            for (int m = 0; m < 2; m++)
                for (int r = 0; r < 3; r++)
                    x[3 * m + r] = frame[m][r][0] * raw[3 * m] + frame[m][r][1] * raw[3 * m + 1]
                                   + frame[m][r][2] * raw[3 * m + 2];
        }
        int64_t pushed = 1;
        if (k == CH + 1) {
            pushed = step(&s, x, v[0]);
            double measured;
            if (s.seen >= s.n && !rate_ok(&s, &measured)) {
                fprintf(stderr, "error: the stream's time stamps come at %.4g Hz, the model runs at %g Hz; export it"
                                " at the stream's rate (exotask export --rate HZ)\n", measured, s.rate);
                return 3;
            }
        } else {
            push(&s, x);
        }
        if (s.seen < s.n) continue; /* no full window yet */
        if (pushed) {
            check(ort->Run(session, NULL, input_names, (const OrtValue *const *)&inputs[s.pos], 1, output_names,
                           (size_t)n_tasks, outputs));
            have_output = 1;
        }
        if (!have_output) continue;
        printf("%lld", index);
        for (int t = 0; t < n_tasks; t++) {
            Task *task = &tasks[t];
            if (task->n_classes) {
                size_t best = 0;
                for (size_t c = 1; c < task->n_values; c++) if (task->values[c] > task->values[best]) best = c;
                printf("\t%s\t%.6f", task->classes[best], task->values[best]);
            } else {
                for (size_t c = 0; c < task->n_values; c++) printf("%s%.6f", c ? "," : "\t", task->values[c]);
            }
        }
        printf("\t%d\n", s.since_bad >= s.n);
    }
    fprintf(stderr, "received %lld lost %lld filled %lld masked %lld dropped %lld (unreadable lines %lld)\n",
            s.started ? s.received : index + 1 - bad_lines, s.lost, s.filled, s.masked, s.dropped, bad_lines);

    for (int t = 0; t < n_tasks; t++) {
        ort->ReleaseValue(tasks[t].value);
        free(tasks[t].values);
        for (int c = 0; c < tasks[t].n_classes; c++) free(tasks[t].classes[c]);
    }
    for (int64_t p = 0; p < s.n; p++) ort->ReleaseValue(inputs[p]);
    free(inputs);
    check(ort->AllocatorFree(alloc, input));
    check(ort->AllocatorFree(alloc, rate_s));
    check(ort->AllocatorFree(alloc, window_s));
    check(ort->AllocatorFree(alloc, channels_s));
    check(ort->AllocatorFree(alloc, tasks_s));
    check(ort->AllocatorFree(alloc, frame_s));
    ort->ReleaseModelMetadata(meta);
    ort->ReleaseMemoryInfo(memory);
    ort->ReleaseSession(session);
    ort->ReleaseSessionOptions(options);
    ort->ReleaseEnv(env);
    free(s.ring);
    free(s.stamps);
    return 0;
}
