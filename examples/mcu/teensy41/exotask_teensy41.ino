// exotask on a Teensy 4.1 (Cortex-M7, 600 MHz, 1 MB RAM, 8 MB flash) with TensorFlow Lite Micro.
//
// Put beside this sketch: model.h (written by `exotask export --out model.tflite --quantize int8`) and
// ../exotask_mcu.h. Build with the Arduino IDE + Teensyduino, or PlatformIO (platform = teensy, board = teensy41),
// with a TFLM library for Arduino (see ../README.md: the TFLM sources with the CMSIS-NN kernels for Cortex-M7).
//
// Each IMU sample is read at the model's rate (EXOTASK_RATE_HZ) on a hardware timer; the loop pushes it into
// exotask's ring buffer, prepares the int8 input tensor, runs the model and decodes gait phase and terrain;
// window_ok gates what the controller does with them.

#include <Arduino.h>
#include <IntervalTimer.h>

#include "tensorflow/lite/micro/micro_interpreter.h"
#include "tensorflow/lite/micro/micro_mutable_op_resolver.h"
#include "tensorflow/lite/schema/schema_generated.h"

#include "model.h"
#include "exotask_mcu.h"

// the arena the export measured with TFLM's own interpreter, with a margin for this target's alignment
constexpr int kArenaBytes = EXOTASK_ARENA_BYTES + 4096;
alignas(16) static uint8_t arena[kArenaBytes];

static exotask_stream stream;
static tflite::MicroInterpreter *interpreter;
static volatile bool sample_due = false;
static IntervalTimer imu_timer;
static uint32_t overruns = 0;

// replace with your IMU driver: fills acc (m/s^2, or the unit the model was trained with) and gyro (rad/s)
static void read_imu(float sample[6]) {
    for (int c = 0; c < 6; c++) sample[c] = 0.0f;
}

static void on_timer() {
    if (sample_due) overruns++;  // the previous sample was not consumed in time
    sample_due = true;
}

void setup() {
    Serial.begin(115200);
    const tflite::Model *model = tflite::GetModel(exotask_model);
    // exactly the operators an exotask int8 model uses (the export checks the flatbuffer holds no others)
    static tflite::MicroMutableOpResolver<7> ops;
    ops.AddConv2D();
    ops.AddMaxPool2D();
    ops.AddFullyConnected();
    ops.AddReshape();
    ops.AddTranspose();
    ops.AddQuantize();
    ops.AddDequantize();
    static tflite::MicroInterpreter micro(model, ops, arena, kArenaBytes);
    interpreter = &micro;
    if (interpreter->AllocateTensors() != kTfLiteOk) {
        Serial.println("error: the tensor arena is too small");
        while (true) {}
    }
    exotask_init(&stream);
    imu_timer.begin(on_timer, 1e6f / EXOTASK_RATE_HZ);
}

void loop() {
    if (!sample_due) return;
    sample_due = false;
    float sample[6];
    read_imu(sample);
    exotask_push(&stream, sample);
    if (!exotask_ready(&stream)) return;

    const uint32_t t0 = micros();
    exotask_prepare(&stream, interpreter->input(0)->data.int8, nullptr);
    if (interpreter->Invoke() != kTfLiteOk) return;
    const float phase = exotask_angle(interpreter->output(0)->data.int8, 0);
    const int terrain = exotask_argmax(interpreter->output(1)->data.int8, 1);
    const uint32_t took = micros() - t0;

    if (exotask_window_ok(&stream)) {
        // the controller acts on phase and terrain here
    }
    static uint32_t n = 0;
    if (++n % 100 == 0) {
        Serial.printf("phase %.1f %%  terrain %s  window_ok %d  update %lu us  overruns %lu\n", phase,
                      exotask_classes_terrain[terrain], exotask_window_ok(&stream), (unsigned long)took,
                      (unsigned long)overruns);
    }
}
