#version 460
// The fixed-function rasteriser, one framebuffer layer per hypothesis (raster_pipeline_body.glsl).
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_shader_explicit_arithmetic_types_int64 : require
#extension GL_ARB_shader_viewport_layer_array : require
#define LAYERED
#include "gpu_layouts.h"
#include "raster_common.glsl"
#include "raster_pipeline_body.glsl"
