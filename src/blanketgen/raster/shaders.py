"""The raster renderer's GLSL programs (OpenGL 3.3 core): the shading program, which lights a
surface like Cycles' Principled material under the sun with a shadow map and the world as
ambient light, and the depth-only program for the shadow map and the holdouts."""

SHADE_VERTEX = """
#version 330
uniform mat4 view_proj;
uniform mat4 light_proj;
in vec3 in_pos;
in vec3 in_normal;
out vec3 v_pos;
out vec3 v_normal;
out vec4 v_light;
void main() {
    v_pos = in_pos;
    v_normal = in_normal;
    v_light = light_proj * vec4(in_pos, 1.0);
    gl_Position = view_proj * vec4(in_pos, 1.0);
}
"""

SHADE_FRAGMENT = """
#version 330
uniform vec3 base_color;
uniform float roughness;
uniform float sheen_weight;
uniform float specular_level;
uniform vec3 sun_dir;
uniform float sun_strength;
uniform vec3 world;
uniform vec3 cam_pos;
uniform sampler2DShadow shadow_map;
in vec3 v_pos;
in vec3 v_normal;
in vec4 v_light;
out vec4 f_color;
const float PI = 3.14159265;

float lit() {
    // 4 bilinear depth comparisons (the sampler compares and filters): a soft edge, as the
    // sun's 10 degree disc gives in Cycles.
    vec3 c = v_light.xyz / v_light.w * 0.5 + 0.5;
    if (c.x < 0.0 || c.x > 1.0 || c.y < 0.0 || c.y > 1.0) return 1.0;
    vec2 texel = 1.0 / vec2(textureSize(shadow_map, 0));
    float seen = 0.0;
    for (int i = 0; i < 4; i++) {
        vec2 o = (vec2(i / 2, i % 2) - 0.5) * 1.5 * texel;
        seen += texture(shadow_map, vec3(c.xy + o, c.z - 0.002));
    }
    return seen / 4.0;
}

vec3 srgb(vec3 c) {
    c = clamp(c, 0.0, 1.0);
    return mix(12.92 * c, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(0.0031308, c));
}

void main() {
    vec3 n = normalize(v_normal);
    vec3 v = normalize(cam_pos - v_pos);
    if (dot(n, v) < 0.0) n = -n;  // cloth and sheets are seen from both sides
    vec3 l = -sun_dir;
    float ndl = max(dot(n, l), 0.0);
    float ndv = max(dot(n, v), 1e-4);
    float sun = sun_strength * ndl * lit();
    vec3 diffuse = base_color * (sun / PI + world);
    // Sheen: the microfibre rim that brightens cloth toward grazing view.
    vec3 sheen = vec3(sheen_weight * 0.25 * pow(1.0 - ndv, 3.0)) * (sun / PI + world);
    // GGX specular, F0 as Principled's (0.08 x specular IOR level), Smith-Schlick shadowing.
    vec3 h = normalize(l + v);
    float a2 = pow(roughness, 4.0);
    float d = a2 / (PI * pow(max(dot(n, h), 0.0) * max(dot(n, h), 0.0) * (a2 - 1.0) + 1.0, 2.0));
    float k = (roughness + 1.0) * (roughness + 1.0) / 8.0;
    float g = ndl / (ndl * (1.0 - k) + k) * ndv / (ndv * (1.0 - k) + k);
    float f0 = 0.08 * specular_level;
    float spec = f0 * d * g / max(4.0 * ndl * ndv, 1e-4);
    vec3 specular = vec3(spec * sun + f0 * dot(world, vec3(0.333)));
    f_color = vec4(srgb(diffuse + sheen + specular), 1.0);
}
"""

DEPTH_VERTEX = """
#version 330
uniform mat4 proj;
in vec3 in_pos;
void main() { gl_Position = proj * vec4(in_pos, 1.0); }
"""

DEPTH_FRAGMENT = """
#version 330
out vec4 f_color;
void main() { f_color = vec4(0.0); }
"""

# The multisample resolve: a triangle over the frame whose fragments average their pixel's
# samples (premultiplied colour and coverage, as clearing to 0 and drawing opaque leaves
# them), divide partly covered pixels' colour by coverage (straight alpha) and write the
# rows top down, the order a numpy image has.
RESOLVE_VERTEX = """
#version 330
void main() { gl_Position = vec4(vec2(gl_VertexID % 2, gl_VertexID / 2) * 4.0 - 1.0, 0.0, 1.0); }
"""

RESOLVE_FRAGMENT = """
#version 330
uniform sampler2DMS frame;
uniform int samples;
out vec4 f_color;
void main() {
    ivec2 size = textureSize(frame);
    ivec2 p = ivec2(int(gl_FragCoord.x), size.y - 1 - int(gl_FragCoord.y));
    vec4 s = vec4(0.0);
    for (int i = 0; i < samples; i++) s += texelFetch(frame, p, i);
    s /= float(samples);
    if (s.a > 0.0 && s.a < 1.0) s.rgb = clamp(s.rgb / s.a, 0.0, 1.0);
    f_color = s;
}
"""
