#version 460
// The fixed-function rasteriser, hypotheses as tiles of one atlas (raster_pipeline_body.glsl).
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_shader_explicit_arithmetic_types_int64 : require
#include "gpu_layouts.h"
#include "raster_common.glsl"
#include "raster_pipeline_body.glsl"
