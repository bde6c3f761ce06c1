/* Run an exotask ONNX model from C through onnxruntime's C API, one sample at a time, as a control loop would.
 *
 *   cc -O2 exotask_stream.c -I$ORT/include -L$ORT/lib -lonnxruntime -o exotask_stream
 *   ./exotask_stream model.onnx < samples.txt      # one sample per line: acc_x acc_y acc_z gyro_x gyro_y gyro_z
 *
 * UNTESTED: this machine has no onnxruntime C headers (docs/deploy.md says how it was checked). It follows the
 * model exotask exports: input "imu" float32 (batch, N, 6), the last N raw samples oldest first (m/s², rad/s);
 * outputs "gait_phase" (batch,) in % and "terrain" (batch, 3) probabilities; N is read from the model.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <onnxruntime_c_api.h>

static const OrtApi *ort;

static void check(OrtStatus *status) {
    if (status != NULL) {
        fprintf(stderr, "error: %s\n", ort->GetErrorMessage(status));
        ort->ReleaseStatus(status);
        exit(1);
    }
}

int main(int argc, char **argv) {
    if (argc != 2) {
        fprintf(stderr, "usage: %s model.onnx < samples.txt\n", argv[0]);
        return 2;
    }
    ort = OrtGetApiBase()->GetApi(ORT_API_VERSION);

    OrtEnv *env;
    OrtSessionOptions *options;
    OrtSession *session;
    check(ort->CreateEnv(ORT_LOGGING_LEVEL_WARNING, "exotask", &env));
    check(ort->CreateSessionOptions(&options));
    check(ort->SetIntraOpNumThreads(options, 1));  /* predictable latency beside the control loop */
    check(ort->CreateSession(env, argv[1], options, &session));

    /* the window length N: the second dimension of the input "imu" */
    OrtTypeInfo *type_info;
    const OrtTensorTypeAndShapeInfo *tensor_info;
    int64_t dims[3];
    check(ort->SessionGetInputTypeInfo(session, 0, &type_info));
    check(ort->CastTypeInfoToTensorInfo(type_info, &tensor_info));
    check(ort->GetDimensions(tensor_info, dims, 3));
    const int64_t n = dims[1];
    ort->ReleaseTypeInfo(type_info);

    /* ring buffer holding each sample twice, so the newest window is one contiguous block: no copy */
    float *ring = calloc((size_t)(2 * n * 6), sizeof(float));
    float last[6] = {0};
    int64_t pos = 0, seen = 0;

    OrtMemoryInfo *memory;
    check(ort->CreateCpuMemoryInfo(OrtArenaAllocator, OrtMemTypeDefault, &memory));
    const int64_t shape[3] = {1, n, 6};
    const char *input_names[] = {"imu"};
    const char *output_names[] = {"gait_phase", "terrain"};
    static const char *terrains[] = {"level_walking", "stair_ascent", "stair_descent"};

    float s[6];
    while (scanf("%f %f %f %f %f %f", &s[0], &s[1], &s[2], &s[3], &s[4], &s[5]) == 6) {
        for (int c = 0; c < 6; c++) {           /* a non-finite value: hold the channel's last finite one */
            if (!isfinite(s[c])) s[c] = last[c];
            last[c] = s[c];
        }
        memcpy(ring + pos * 6, s, sizeof s);
        memcpy(ring + (pos + n) * 6, s, sizeof s);
        pos = (pos + 1) % n;
        if (++seen < n) continue;               /* no full window yet */

        OrtValue *input = NULL;
        OrtValue *outputs[2] = {NULL, NULL};
        check(ort->CreateTensorWithDataAsOrtValue(memory, ring + pos * 6, (size_t)(n * 6) * sizeof(float), shape, 3,
                                                  ONNX_TENSOR_ELEMENT_DATA_TYPE_FLOAT, &input));
        check(ort->Run(session, NULL, input_names, (const OrtValue *const *)&input, 1, output_names, 2, outputs));
        float *phase, *p;
        check(ort->GetTensorMutableData(outputs[0], (void **)&phase));
        check(ort->GetTensorMutableData(outputs[1], (void **)&p));
        int best = 0;
        for (int k = 1; k < 3; k++) if (p[k] > p[best]) best = k;
        printf("%.2f %s %.3f\n", phase[0], terrains[best], p[best]);
        ort->ReleaseValue(outputs[0]);
        ort->ReleaseValue(outputs[1]);
        ort->ReleaseValue(input);
    }
    ort->ReleaseMemoryInfo(memory);
    ort->ReleaseSession(session);
    ort->ReleaseSessionOptions(options);
    ort->ReleaseEnv(env);
    free(ring);
    return 0;
}
