// light_groups.glsl: the culled lighting's light groups, LIGHT_WINDOWS uniform-buffer
// batches of LIGHTS_PER_BATCH lights each, one dispatch per group (plan/batches.rs,
// LightBatches::groups). cull.comp hands out work per group; lighting_culled.comp walks
// one group per dispatch.

#ifndef LIGHT_GROUPS_GLSL
#define LIGHT_GROUPS_GLSL

const uint LIGHTS_PER_GROUP = LIGHT_WINDOWS * LIGHTS_PER_BATCH;

uint light_groups_of(uint lights) {
    return max((lights + LIGHTS_PER_GROUP - 1u) / LIGHTS_PER_GROUP, 1u);
}

#endif
