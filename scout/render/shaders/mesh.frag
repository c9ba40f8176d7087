#version 330 core
// scout's forward-pass fragment shader, used in place of pyrender's mesh.frag (same inputs and uniform
// names, so pyrender's renderer drives it unchanged). Hand-written for speed on Mesa's llvmpipe: Lambert
// diffuse plus a Blinn-Phong highlight, light loops with compile-time bounds (pyrender's dynamic loops over
// uniform arrays and 36-tap PCF cost 2-3x here), one spot-shadow tap. Faces are lit from the side seen.

struct DirectionalLight { vec3 color; float intensity; vec3 direction; };
struct PointLight { vec3 color; float intensity; vec3 position; };
struct SpotLight {
    vec3 color; float intensity; vec3 position; vec3 direction;
    float light_angle_scale; float light_angle_offset;
#ifdef SPOT_LIGHT_SHADOWS
    sampler2D shadow_map; mat4 light_matrix;
#endif
};
struct Material {
    vec4 base_color_factor; float metallic_factor; float roughness_factor;
#ifdef HAS_BASE_COLOR_TEX
    sampler2D base_color_texture;
#endif
};

// The rigs in scout/render/lighting.py use at most 4 directional, 2 spot and 2 point lights.
const int DIRECTIONAL_CAP = MAX_DIRECTIONAL_LIGHTS < 4 ? MAX_DIRECTIONAL_LIGHTS : 4;
const int SPOT_CAP = MAX_SPOT_LIGHTS < 2 ? MAX_SPOT_LIGHTS : 2;
const int POINT_CAP = MAX_POINT_LIGHTS < 2 ? MAX_POINT_LIGHTS : 2;
const float PI = 3.141592653589793;
const float F0 = 0.04;  // dielectric specular reflectance

uniform Material material;
uniform DirectionalLight directional_lights[MAX_DIRECTIONAL_LIGHTS];
uniform int n_directional_lights;
uniform SpotLight spot_lights[MAX_SPOT_LIGHTS];
uniform int n_spot_lights;
uniform PointLight point_lights[MAX_POINT_LIGHTS];
uniform int n_point_lights;
uniform vec3 cam_pos;
uniform vec3 ambient_light;

in vec3 frag_position;
in vec3 frag_normal;
#ifdef TEXCOORD_0_LOC
in vec2 uv_0;
#endif
#ifdef COLOR_0_LOC
in vec4 color_multiplier;
#endif
out vec4 frag_color;

float shininess;

// Outgoing linear radiance per unit incoming radiance from direction l (diffuse albedo applied later).
vec2 reflectance(vec3 n, vec3 v, vec3 l)
{
    float nl = max(dot(n, l), 0.0);
    float nh = max(dot(n, normalize(l + v)), 0.0);
    float spec = F0 * (shininess + 8.0) / (8.0 * PI) * pow(nh, shininess);
    return vec2((1.0 - F0) * nl / PI, spec * nl);
}

void main()
{
    vec4 base = material.base_color_factor;
#ifdef HAS_BASE_COLOR_TEX
    base *= pow(texture(material.base_color_texture, uv_0), vec4(2.2, 2.2, 2.2, 1.0));  // sRGB -> linear
#endif
#ifdef COLOR_0_LOC
    base *= color_multiplier;
#endif
    float alpha = max(material.roughness_factor * material.roughness_factor, 0.05);
    shininess = 2.0 / (alpha * alpha) - 2.0;

    vec3 n = normalize(frag_normal);
    vec3 v = normalize(cam_pos - frag_position);
    if (dot(n, v) < 0.0) n = -n;

    vec3 diffuse = ambient_light;
    vec3 specular = vec3(0.0);
    for (int i = 0; i < DIRECTIONAL_CAP; i++) {
        if (i >= n_directional_lights) break;
        vec2 r = reflectance(n, v, -directional_lights[i].direction);
        vec3 radiance = directional_lights[i].color * directional_lights[i].intensity;
        diffuse += r.x * radiance;
        specular += r.y * radiance;
    }
    for (int i = 0; i < SPOT_CAP; i++) {
        if (i >= n_spot_lights) break;
        vec3 d = spot_lights[i].position - frag_position;
        float dist2 = dot(d, d);
        vec3 l = d * inversesqrt(dist2);
        float cone = clamp(dot(spot_lights[i].direction, -l) * spot_lights[i].light_angle_scale
                           + spot_lights[i].light_angle_offset, 0.0, 1.0);
        float lit = spot_lights[i].intensity * cone * cone / dist2;
#ifdef SPOT_LIGHT_SHADOWS
        vec4 p = spot_lights[i].light_matrix * vec4(frag_position, 1.0);
        vec3 q = p.xyz / p.w * 0.5 + 0.5;
        float bias = max(0.002 * (1.0 - max(dot(n, l), 0.0)), 0.0002) / p.w;
        if (q.z <= 1.0 && q.z - bias > texture(spot_lights[i].shadow_map, q.xy).r) lit = 0.0;
#endif
        vec2 r = reflectance(n, v, l);
        diffuse += r.x * lit * spot_lights[i].color;
        specular += r.y * lit * spot_lights[i].color;
    }
    for (int i = 0; i < POINT_CAP; i++) {
        if (i >= n_point_lights) break;
        vec3 d = point_lights[i].position - frag_position;
        float dist2 = dot(d, d);
        vec2 r = reflectance(n, v, d * inversesqrt(dist2));
        vec3 radiance = point_lights[i].color * point_lights[i].intensity / dist2;
        diffuse += r.x * radiance;
        specular += r.y * radiance;
    }
    vec3 color = base.rgb * diffuse + specular;
    frag_color = vec4(clamp(pow(color, vec3(1.0 / 2.2)), 0.0, 1.0), 1.0);  // linear -> display
}
