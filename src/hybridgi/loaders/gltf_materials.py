"""glTF materials (metallic-roughness as a weighted sum of components), textures, samplers and images.
`Materials` is a part of gltf._Importer."""
from __future__ import annotations

import io
import math

import numpy as np

from ..scene.graph import Component, Material, Texture, TexturedParam
from ..scene.material import MAX_TEXTURED_COMPONENTS, is_textured
from .gltf_container import _read_bytes, _short


class Materials:
    # glTF's metallic-roughness model as a weighted sum of components (paper eq. 11; the table in
    # docs/scene-format.md, "glTF 2.0", is the reference). With base colour c(x) = factor * texture,
    # metallic m(x) and roughness r(x) (alpha = r^2, glTF's own definition), the dielectric's F0 =
    # s min(F0_ior sc, 1) (F0_ior = ((ior - 1) / (ior + 1))^2 = 0.04 at IOR 1.5; specular s and specular
    # colour sc from KHR_materials_specular, default 1) and the clearcoat's K = 1 - 0.04 cc:
    #   lambert          weight K (1 - m) (1 - max F0) c(x)
    #   rough_conductor  weight K (1 - m) F0         eta 1e-4, k 1e4 (F ~ 1): the dielectric specular
    #   rough_conductor  weight K m c(x)             eta 1e-4, k 1e4 (F ~ 1): the metal, reflectance c(x)
    #   rough_conductor  weight 0.04 cc(x)           the clearcoat (KHR_materials_clearcoat), its own alpha
    # The Fresnel terms are taken at normal incidence (the white conductors reflect their weight at every
    # angle), as glTF's F0 without its Schlick rise to F90; the weights sum to <= 1 per channel (eq. 12).
    # A texel-varying c and m make weights that are products of two lookups: c is the weight texture, m the
    # weight factor (Component.weight_factor, offset + scale * B), each filtered on its own as glTF asks.
    # A component whose scalar factor (1 - m or m) is 0 everywhere is left out.
    F0_DIELECTRIC = 0.04  # ((1.5 - 1) / (1.5 + 1))^2
    COAT_F0 = 0.04  # KHR_materials_clearcoat: the coat's IOR is fixed at 1.5
    WHITE_CONDUCTOR = {"eta": 1e-4, "k": 1e4}  # Fresnel ~ 1 at every angle: the weight is the reflectance

    def material(self, mi, pp):
        """(Material, emitted radiance or None, two_sided) of a primitive's `material`."""
        if mi is None:
            if None not in self.materials:  # the glTF default material: white, metallic 1, roughness 1
                self.material_ext = {}
                self.materials[None] = (self.metal_rough("gltf-default", np.ones(3), None, 1.0, 1.0), None, False,
                                        None)
            return self.materials[None]
        mi = self.index({"material": mi}, "material", pp, "materials")
        if mi in self.materials:
            return self.materials[mi]
        m, p = self.top("materials")[mi], f"$.materials[{mi}]"
        name = self.field(m, "name", p, "str", None) or f"materials[{mi}]"
        pbr = self.field(m, "pbrMetallicRoughness", p, "object", {})
        bp = f"{p}.pbrMetallicRoughness"
        base = self.field(pbr, "baseColorFactor", bp, "numbers", np.ones(4), n=4, lo=0, hi=1)
        metal = self.field(pbr, "metallicFactor", bp, "number", 1.0, lo=0, hi=1)
        rough = self.field(pbr, "roughnessFactor", bp, "number", 1.0, lo=0, hi=1)
        tex = None  # (linear RGBA texels, filter, wrap, uv transform) of the base-colour texture
        if "baseColorTexture" in pbr:
            tex = self.texture(pbr, "baseColorTexture", bp)
        mr = None  # the metallic-roughness texture: linear data (not sRGB), G = roughness, B = metallic
        if "metallicRoughnessTexture" in pbr:
            mr = self.texture(pbr, "metallicRoughnessTexture", bp, srgb=False)
        two_sided = self.field(m, "doubleSided", p, "bool", False)
        emission = self.field(m, "emissiveFactor", p, "numbers", np.zeros(3), n=3, lo=0, hi=1)
        self.material_ext = {}  # what this material's extensions found (transmission, volume, ior, specular, ...)
        self.material_name = name
        for fn, ext, ep in self.extensions_at("material", m, p):
            emission = fn(self, ext, ep, emission)
        btex = None if tex is None else self.texture_object(tex, f"{name}/baseColor")
        alpha = self.alpha_texture(m, p, name, base[3], tex)
        nmap = self.normal_map(m, p, name) if "normalTexture" in m else None
        trans = self.material_ext.get("transmission", 0.0)
        if trans > 0 and mr is not None:
            self.warn(f"{bp}.metallicRoughnessTexture", "a metallicRoughnessTexture on a transmissive material "
                      "(KHR_materials_transmission) is not supported yet: the metallic and roughness factors are used")
        if trans > 0 and self.material_ext.get("ior") == 0:
            self.fail(f"{p}.extensions.KHR_materials_ior.ior", "an IOR of 0 (infinite) on a transmissive material "
                      "(KHR_materials_transmission): expected an IOR >= 1")
        if trans > 0:
            for e in ("specular", "clearcoat"):
                if e in self.material_ext:
                    self.warn(f"{p}.extensions.KHR_materials_{e}", f"material '{name}': KHR_materials_{e} on a "
                              "transmissive material (KHR_materials_transmission) is not supported yet: ignored")
        if trans == 0 and "volume" in self.material_ext:
            self.warn(f"{p}.extensions.KHR_materials_volume", "a volume without KHR_materials_transmission (or "
                      "with a transmissionFactor of 0) lies behind an opaque surface: ignored")
        if trans > 0:
            mat = self.transmissive(name, base[:3], btex, metal, rough, trans, two_sided=two_sided, alpha=alpha,
                                    normal_map=nmap)
            medium = self.volume_medium(name)
            if medium is not None:
                self.media_of[id(mat)] = medium
        else:
            mat = self.metal_rough(name, base[:3], btex, metal, rough, mr=mr, two_sided=two_sided, alpha=alpha,
                                   normal_map=nmap)
        if "occlusionTexture" in m:
            # ignored, as the glTF spec allows: a path tracer computes the occlusion it approximates
            self.field(m, "occlusionTexture", p, "object")
        etex = None  # emissiveTexture (sRGB) x emissiveFactor (x emissiveStrength): a textured area emitter
        if "emissiveTexture" in m and emission.max() > 0:
            et = self.texture(m, "emissiveTexture", p)
            if et is not None:
                etex = self.texture_object(et, f"{name}/emissive")
        self.materials[mi] = (mat, tuple(emission) if emission.max() > 0 else None, two_sided, etex)
        return self.materials[mi]

    def dielectric_f0(self):
        """(F0 RGB, max F0) of the opaque model's dielectric specular: KHR_materials_specular's
        s * min(F0_ior * sc, 1) with F0_ior from KHR_materials_ior (0.04 at the default IOR 1.5; IOR 0 is
        the spec's infinite IOR, F0 = 1), and the max of it that attenuates the diffuse (glTF's fresnel_mix)."""
        eta = self.material_ext.get("ior", 1.5)
        f0 = 1.0 if eta == 0 else ((eta - 1) / (eta + 1)) ** 2
        sp = self.material_ext.get("specular", {"factor": 1.0, "color": np.ones(3)})
        F0 = sp["factor"] * np.minimum(f0 * np.asarray(sp["color"], np.float64), 1.0)
        return F0, float(F0.max())

    def specular_texture(self, name, free):
        """KHR_materials_specular's specularTexture (A channel) s(x) on the F0 of dielectric_f0: (the
        specular lobe's weight factor s(x), the Lambert's 1 - s(x) max F0) when the weights have a free weight
        factor (`free`: no per-texel metallic or clearcoat); None, None otherwise, the texture's mean then
        folded into F0 (warned unless constant)."""
        sp = self.material_ext.get("specular")
        t = None if sp is None else sp.get("texture")
        if t is None:
            return None, None
        a = t[0][..., 3].astype(np.float64)
        F0, F0max = self.dielectric_f0()
        if free and not np.all(a == a.flat[0]) and F0max > 0:
            tex = self.texture_object(t, f"{name}/specular")
            return TexturedParam(tex, "a"), TexturedParam(tex, "a", scale=-F0max, offset=1.0)
        if not np.all(a == a.flat[0]):
            self.warn(f"{sp['path']}.specularTexture", f"material '{name}': a per-texel specular together with a "
                      f"per-texel metallic or clearcoat is not supported: specularTexture is averaged into "
                      f"{float(a.mean()):.4g}")
        sp["factor"] = sp["factor"] * float(a.mean())
        return None, None

    def roughness_alpha(self, name, rough, mr, channel="g"):
        """GGX alpha of glTF roughness r = factor * texture channel: a constant max(r^2, ALPHA_MIN), or a
        TexturedParam alpha = (factor * G(x))^2 (filtered r, then squared: exact) whose texels below
        sqrt(ALPHA_MIN) / factor are raised to it (as the constant is clamped, per texel before filtering).
        Returns (alpha, the Texture used, or None)."""
        if mr is None or rough == 0:
            return max(rough * rough, self.ALPHA_MIN), None
        texels, filt, wrap, uvt = mr
        ci = "rgba".index(channel)
        g = texels[..., ci].astype(np.float64)
        rt = texels
        if np.min(rough * g) ** 2 < self.ALPHA_MIN:
            rt = texels.copy()
            rt[..., ci] = np.maximum(g, np.sqrt(self.ALPHA_MIN) / rough).astype(np.float32)
        rtex = self.texture_object(mr, f"{name}/metallicRoughness") if rt is texels else \
            Texture(rt, filter=filt, wrap=wrap, name=f"{name}/roughness", uv_transform=uvt)
        return TexturedParam(rtex, channel, scale=rough, square=True), rtex

    def metal_rough(self, name, c, btex, metal, rough, mr=None, **kw) -> Material:
        """The opaque model of the table above. mr: the metallicRoughnessTexture or None: roughness per texel
        (a textured alpha), metallic per texel (weight factors 1 - m(x) and m(x) on the B channel)."""
        c = np.clip(np.asarray(c, np.float64), 0.0, 1.0)
        alpha, rtex = self.roughness_alpha(name, rough, mr)
        ggx = dict(self.WHITE_CONDUCTOR, alpha_x=alpha)
        mfac = None  # per-texel metallic: the Texture whose B channel, times `metal`, is m(x)
        if mr is not None and metal > 0:
            b = metal * mr[0][..., 2].astype(np.float64)
            if not np.all(b == b.flat[0]):
                mfac = rtex if rtex is not None else self.texture_object(mr, f"{name}/metallicRoughness")
            else:
                metal = float(b.flat[0])
        elif mr is not None:
            metal = 0.0
        K, kfac = self.clearcoat_base(name, mfac is not None)
        sfac, lfac = self.specular_texture(name, mfac is None and kfac is None)  # per-texel s(x), or folded in
        F0, F0max = self.dielectric_f0()
        lam_w = K * (1 - F0max) * c if lfac is None else K * c  # (1 - s(x) max F0 is then the factor lfac)
        spec_w = K * F0
        met_w = K * c
        comps = []
        if mfac is None:
            if metal < 1 and (F0max < 1 or lfac is not None):
                comps.append(Component("lambert", tuple((1 - metal) * lam_w), weight_texture=btex,
                                       weight_factor=kfac if lfac is None else lfac))
            if metal < 1 and np.any(F0 > 0):
                comps.append(Component("rough_conductor", tuple((1 - metal) * spec_w), dict(ggx),
                                       weight_factor=kfac if sfac is None else sfac))
            if metal > 0:
                comps.append(Component("rough_conductor", tuple(metal * met_w), dict(ggx), weight_texture=btex,
                                       weight_factor=kfac))
        else:
            one_minus = TexturedParam(mfac, "b", scale=-metal, offset=1.0)
            if F0max < 1:
                comps.append(Component("lambert", tuple(lam_w), weight_texture=btex, weight_factor=one_minus))
            if np.any(F0 > 0):
                comps.append(Component("rough_conductor", tuple(spec_w), dict(ggx), weight_factor=one_minus))
            comps.append(Component("rough_conductor", tuple(met_w), dict(ggx), weight_texture=btex,
                                   weight_factor=TexturedParam(mfac, "b", scale=metal)))
        comps += self.coat_components(name, sum(1 for x in comps if any(is_textured(v) for v in x.params.values())))
        return Material(name, type="bsdf", components=comps, **kw)

    def clearcoat_base(self, name, metal_textured):
        """KHR_materials_clearcoat, the base beneath the coat: (K, K's weight factor or None). The coat is
        a white GGX lobe of weight 0.04 cc(x) (coat_components: F0 of its fixed IOR 1.5, cc = factor * R of
        clearcoatTexture); the base is attenuated by K = 1 - 0.04 cc(x), the coat's Fresnel at normal
        incidence (glTF's coated = mix(base, coat, cc F(theta)) with F taken at theta = 0, so the weights
        keep summing to <= 1). A texel-varying cc attenuates the base per texel through the weight factor,
        unless the metallic is per texel too (a third texture): then K uses cc's maximum (warned)."""
        cc = self.material_ext.get("clearcoat")
        if cc is None or cc["factor"] == 0:
            return 1.0, None
        f0, t = self.COAT_F0, cc["texture"]
        if t is None:
            return 1.0 - f0 * cc["factor"], None
        r = cc["factor"] * t[0][..., 0].astype(np.float64)
        if np.all(r == r.flat[0]):
            return 1.0 - f0 * float(r.flat[0]), None
        if metal_textured:
            self.warn(cc["path"] + ".clearcoatTexture", f"material '{name}': a clearcoat texture together with a "
                      "per-texel metallic: the base under the coat is attenuated by the coat's largest Fresnel, "
                      f"1 - 0.04 x {float(r.max()):.4g} (not per texel)")
            return 1.0 - f0 * float(r.max()), None
        ctex = self.texture_object(t, f"{name}/clearcoat")
        return 1.0, TexturedParam(ctex, "r", scale=-f0 * cc["factor"], offset=1.0)

    def coat_components(self, name, base_textured):
        """The clearcoat lobe (see clearcoat_base): alpha = (clearcoatRoughnessFactor * G)^2, per texel
        unless the base already has the most components with textured parameters a material can have
        (then averaged, warned)."""
        cc = self.material_ext.get("clearcoat")
        if cc is None or cc["factor"] == 0:
            return []
        f0, rough, rt = self.COAT_F0, cc["roughness"], cc["roughness_texture"]
        if rt is not None and rough > 0 and base_textured >= MAX_TEXTURED_COMPONENTS:
            g = rough * rt[0][..., 1].astype(np.float64)
            if not np.all(g == g.flat[0]):
                self.warn(cc["path"] + ".clearcoatRoughnessTexture", f"material '{name}': the base already has "
                          f"{base_textured} components with a per-texel roughness (the most a material can have): "
                          f"the clearcoat roughness is averaged into {float(g.mean()):.4g}")
            rough, rt = float(g.mean()), None
        alpha, _ = self.roughness_alpha(f"{name}/clearcoat", rough, rt)
        kw, w, t = {}, f0 * cc["factor"], cc["texture"]
        if t is not None:
            r = cc["factor"] * t[0][..., 0].astype(np.float64)
            if np.all(r == r.flat[0]):
                w = f0 * float(r.flat[0])
            else:
                w, kw["weight_factor"] = f0, TexturedParam(self.texture_object(t, f"{name}/clearcoat"), "r",
                                                           scale=cc["factor"])
        if w == 0:
            return []
        return [Component("rough_conductor", w, dict(self.WHITE_CONDUCTOR, alpha_x=alpha), **kw)]

    ALPHA_MIN = 1e-3  # the smallest GGX alpha used for glTF roughness (alpha = r^2)

    def transmissive(self, name, c, texture, metal, rough, trans, **kw) -> Material:
        """KHR_materials_transmission (factor t) on the metallic-roughness model: glTF's dielectric BRDF becomes
        mix(diffuse, specular BTDF, t), so the (1 - m) part splits into (1 - t) of metal_rough's Lambert +
        specular and t of a dielectric (IOR from KHR_materials_ior, default 1.5) whose weight is the base colour
        (glTF tints the transmission by it; here its reflection too); the metal keeps m c. Smooth (r^2 below
        ALPHA_MIN) -> `dielectric`, else `rough_dielectric` with alpha = r^2; thin-walled (KHR_materials_volume
        thicknessFactor 0, or no volume) -> `thin_dielectric`, glTF's thin-wall model. The weights sum to
        (1 - m)(1 - t)(0.96 c + 0.04) + (1 - m) t c + m c <= 1 per channel (eq. 12)."""
        c = np.clip(np.asarray(c, np.float64), 0.0, 1.0)
        eta = self.material_ext.get("ior", 1.5)
        vol = self.material_ext.get("volume")
        thin = vol is None or vol["thickness"] == 0
        alpha = max(rough * rough, self.ALPHA_MIN)
        ggx = dict(self.WHITE_CONDUCTOR, alpha_x=alpha)
        comps = []
        d = (1 - metal) * (1 - trans)
        if d > 0:
            comps.append(Component("lambert", tuple(d * (1 - self.F0_DIELECTRIC) * c), weight_texture=texture))
            comps.append(Component("rough_conductor", d * self.F0_DIELECTRIC, dict(ggx)))
        if metal < 1:
            w = tuple((1 - metal) * trans * c)
            if thin:
                comps.append(Component("thin_dielectric", w, {"eta": eta}, weight_texture=texture))
            elif rough * rough < self.ALPHA_MIN:
                comps.append(Component("dielectric", w, {"eta": eta}, weight_texture=texture))
            else:
                comps.append(Component("rough_dielectric", w, {"eta": eta, "alpha_x": alpha}, weight_texture=texture))
        if metal > 0:
            comps.append(Component("rough_conductor", tuple(metal * c), dict(ggx), weight_texture=texture))
        return Material(name, type="bsdf", components=comps, **kw)

    def volume_medium(self, name):
        """The interior medium of a transmissive material's KHR_materials_volume: homogeneous and purely
        absorbing, sigma_a = -ln(attenuationColor) / attenuationDistance per channel (the glTF spec's Beer's law,
        T(x) = attenuationColor^(x / attenuationDistance)); None for an infinite distance, a white colour or a
        thin wall (thicknessFactor 0). A colour channel of 0 (opaque at any depth) is clamped to 1e-9."""
        vol = self.material_ext.get("volume")
        if vol is None or vol["thickness"] == 0 or not math.isfinite(vol["distance"]):
            return None
        sigma = -np.log(np.maximum(vol["color"], 1e-9)) / vol["distance"]
        if not np.any(sigma > 0):
            return None
        from ..scene.media import Medium
        return Medium("homogeneous", sigma_t=tuple(float(x) for x in sigma), albedo=0.0, name=f"{name}/volume")

    def interior_of(self, mat):
        """The medium inside a primitive with this material (KHR_materials_volume), or None."""
        return self.media_of.get(id(mat)) if mat is not None else None

    def alpha_texture(self, m, p, name, factor, tex):
        """Material.alpha for alphaMode MASK (alpha thresholded at alphaCutoff into 0/1) or BLEND (alpha kept:
        hybridgi's stochastic cut-out opacity, not ordered blending), or None when opaque."""
        mode = self.field(m, "alphaMode", p, "str", "OPAQUE")
        if mode not in ("OPAQUE", "MASK", "BLEND"):
            self.fail(f"{p}.alphaMode", f"expected \"OPAQUE\", \"MASK\" or \"BLEND\", got {_short(mode)}")
        cutoff = self.field(m, "alphaCutoff", p, "number", 0.5, lo=0)
        if mode == "OPAQUE":
            return None
        uvt = None
        if tex is None:
            a = np.full((1, 1), factor, np.float32)
            filt, wrap = "nearest", "clamp"
        else:
            a, filt, wrap, uvt = tex[0][..., 3] * np.float32(factor), tex[1], tex[2], tex[3]
        if mode == "MASK":
            a = (a >= cutoff).astype(np.float32)
        if np.all(a >= 1):
            return None  # opaque everywhere: no traversal filter needed
        t = np.ones(a.shape + (4,), np.float32)
        t[..., 3] = a
        return Texture(t, filter=filt, wrap=wrap, name=f"{name}/alpha", uv_transform=uvt)

    def normal_map(self, m, p, name):
        nt = self.texture(m, "normalTexture", p, srgb=False)
        if nt is None:
            return None
        uvt = nt[3]
        if uvt is not None and not (uvt[0, 1] == 0 and uvt[1, 0] == 0 and uvt[0, 0] > 0 and uvt[1, 1] > 0):
            # the frame below comes from the triangle's own uvs: a rotated or mirrored lookup would need it
            # turned likewise
            self.warn(f"{p}.normalTexture.extensions.KHR_texture_transform", "a rotated or mirrored normal map: "
                      "the tangent frame follows the untransformed TEXCOORD_0 (the normals are tilted the wrong way)")
        scale = self.field(m["normalTexture"], "scale", f"{p}.normalTexture", "number", 1.0)
        if scale != 1:
            self.warn(f"{p}.normalTexture.scale", f"a normal scale of {scale:.4g} is not supported yet: scale 1 is used")
        # No channel flip: glTF's tangent space is (T along +u, B = N x T, N) with +Y up in the image, and
        # hybridgi's normal-map frame is (dp/du, n x dp/du, n) with v down the image, so n x dp/du points up
        # the image too (for a mapping that is not mirrored, glTF's tangent.w = +1): the two frames are the
        # same and the texels are used as stored (2 rgb - 1). Flipping G would tilt every normal the wrong
        # way (tests/test_gltf.py::test_normal_texture_frame renders the difference).
        return self.texture_object(nt, f"{name}/normal")

    def texture_object(self, tex, name):
        """One Texture per (decoded image, filter, wrap, uv transform), shared by the materials that use it."""
        key = (id(tex[0]), tex[1], tex[2], None if tex[3] is None else tex[3].tobytes())
        if key not in self.texture_objects:
            self.texture_objects[key] = Texture(tex[0], filter=tex[1], wrap=tex[2], name=name, uv_transform=tex[3])
        return self.texture_objects[key]

    def texture(self, o, key, path, srgb=True):
        """(linear RGBA texels (H, W, 4), filter, wrap, uv transform (3x3) or None) of the textureInfo
        o[key], or None (warned). RGB is decoded from sRGB when srgb; alpha is always linear."""
        info = self.field(o, key, path, "object")
        tp = f"{path}.{key}"
        ti = self.index(info, "index", tp, "textures")
        self.texture_ext = {}  # what the textureInfo's extensions found (KHR_texture_transform: uv_transform)
        for fn, ext, ep in self.extensions_at("textureInfo", info, tp):
            fn(self, ext, ep)
        uvt = self.texture_ext.get("uv_transform")
        tc = self.texture_ext.get("texCoord", self.field(info, "texCoord", tp, "int", 0, lo=0))
        if tc != 0:
            self.warn(f"{tp}.texCoord", "only TEXCOORD_0 is loaded: the texture is looked up with TEXCOORD_0")
        tex, xp = self.top("textures")[ti], f"$.textures[{ti}]"
        si = self.index(tex, "source", xp, "images", None)
        if si is None:
            self.warn(xp, "the texture has no PNG/JPEG `source` (only an extension's image, e.g. KTX2 or WebP?); "
                      "ignored")
            return None
        filt, wrap = self.sampler(tex, xp)
        if si not in self.images:
            self.images[si] = self.image(si)
        raw = self.images[si]
        if raw is None:
            return None
        k = (si, bool(srgb))
        if k not in self.decoded:
            from ..codecs.image import srgb_to_linear
            t = raw.copy()
            if srgb:
                t[..., :3] = srgb_to_linear(t[..., :3])
            self.decoded[k] = t
        return self.decoded[k], filt, wrap, uvt

    def sampler(self, tex, xp):
        """(filter, wrap) of a texture's glTF sampler (default: bilinear, repeat)."""
        si = self.index(tex, "sampler", xp, "samplers", None)
        if si is None:
            return "bilinear", "repeat"
        s, sp = self.top("samplers")[si], f"$.samplers[{si}]"
        mag = self.field(s, "magFilter", sp, "int", None)
        if mag not in (None, 9728, 9729):
            self.fail(f"{sp}.magFilter", f"expected 9728 (NEAREST) or 9729 (LINEAR), got {mag}")
        self.field(s, "minFilter", sp, "int", None)  # no mipmaps: the magnification filter is used throughout
        wraps = {33071: "clamp", 10497: "repeat", 33648: "repeat"}
        ws = []
        for key in ("wrapS", "wrapT"):
            w = self.field(s, key, sp, "int", 10497)
            if w not in wraps:
                self.fail(f"{sp}.{key}", f"expected 33071 (CLAMP_TO_EDGE), 33648 (MIRRORED_REPEAT) or "
                                         f"10497 (REPEAT), got {w}")
            if w == 33648 and 33648 not in ws:
                self.warn(f"{sp}.{key}", "MIRRORED_REPEAT is not supported yet: REPEAT is used")
            ws.append(w)
        ws = [wraps[w] for w in ws]
        if ws[0] != ws[1]:
            self.warn(sp, f"different wrapS and wrapT are not supported: '{ws[0]}' (wrapS) is used for both")
        return ("nearest" if mag == 9728 else "bilinear"), ws[0]

    def image(self, si):
        """The image's texels as stored: float32 RGBA (H, W, 4) in [0, 1] (8-bit / 255, no sRGB decoding),
        or None (warned, lenient)."""
        im, ip = self.top("images")[si], f"$.images[{si}]"
        uri = self.field(im, "uri", ip, "str", None)
        mime = self.field(im, "mimeType", ip, "str", None)
        where = f"{ip}.uri"
        if uri is not None and not uri.startswith("data:"):
            f = self.resolve(uri, where)
            data, err = _read_bytes(f)
            if err is not None:
                self.unsupported(where, f"image file not found: {f}" if err == "missing"
                                 else f"cannot read image file {f} ({err})")
                return None
        elif uri is not None:
            data, mime = self.data_uri(uri, where)
        elif "bufferView" in im:
            where = f"{ip}.bufferView"
            data = bytes(self.buffer_view(self.index(im, "bufferView", ip, "bufferViews"))[0])
        else:
            self.fail(ip, "expected a 'uri' or a 'bufferView'")
        from PIL import Image, UnidentifiedImageError
        fmt, a, err = None, None, None
        try:
            with Image.open(io.BytesIO(data)) as img:
                fmt = img.format
                if fmt in ("PNG", "JPEG"):
                    wide = img.mode.startswith("I;16") or img.mode == "I"
                    if wide:  # 16-bit grey
                        g = np.asarray(img, dtype=np.float32) / 65535.0
                        a = np.stack([g, g, g, np.ones_like(g)], axis=2)
                    else:
                        a = np.asarray(img.convert("RGBA"), dtype=np.float32) / 255.0
        except (OSError, UnidentifiedImageError) as e:
            err = str(e)
        if err is not None:
            self.unsupported(where, f"not a readable PNG or JPEG image ({err})")
            return None
        if a is None:
            self.unsupported(where, f"image format {fmt} ({mime or 'no mimeType'}) is not supported; "
                             "expected PNG or JPEG")
            return None
        return np.ascontiguousarray(a, dtype=np.float32)
