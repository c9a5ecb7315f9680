"""glTF materials (metallic-roughness as a weighted sum of components), textures, samplers and images.
`Materials` is a part of gltf._Importer."""
from __future__ import annotations

import io
import math

import numpy as np

from ..scene.graph import Component, Material, Texture, TexturedParam
from .gltf_container import _read_bytes, _short


class Materials:
    # glTF's metallic-roughness model as a weighted sum of components (paper eq. 11; the table in
    # docs/scene-format.md, "glTF 2.0", is the reference). With base colour c(x) = factor * texture,
    # metallic m and roughness r (alpha = r^2, glTF's own definition):
    #   lambert          weight (1 - m) * 0.96 * c(x)
    #   rough_conductor  weight (1 - m) * 0.04         eta 1e-4, k 1e4 (F ~ 1): the dielectric specular, F0 of IOR 1.5
    #   rough_conductor  weight m * c(x)               eta 1e-4, k 1e4 (F ~ 1): the metal, reflectance c(x)
    # The weights sum to (1 - m) + m c <= 1 per channel, so eq. 12 holds without normalize. A component
    # whose scalar factor (1 - m or m) is 0 is left out.
    F0_DIELECTRIC = 0.04  # ((1.5 - 1) / (1.5 + 1))^2
    WHITE_CONDUCTOR = {"eta": 1e-4, "k": 1e4}  # Fresnel ~ 1 at every angle: the weight is the reflectance

    def material(self, mi, pp):
        """(Material, emitted radiance or None, two_sided) of a primitive's `material`."""
        if mi is None:
            if None not in self.materials:  # the glTF default material: white, metallic 1, roughness 1
                self.materials[None] = (self.metal_rough("gltf-default", np.ones(3), None, 1.0, 1.0), None, False, None)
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
        tex = None  # (linear RGBA texels, filter, wrap) of the base-colour texture
        if "baseColorTexture" in pbr:
            tex = self.texture(pbr, "baseColorTexture", bp)
        mr = None  # the metallic-roughness texture: linear data (not sRGB), G = roughness, B = metallic
        if "metallicRoughnessTexture" in pbr:
            mr = self.texture(pbr, "metallicRoughnessTexture", bp, srgb=False)
        two_sided = self.field(m, "doubleSided", p, "bool", False)
        emission = self.field(m, "emissiveFactor", p, "numbers", np.zeros(3), n=3, lo=0, hi=1)
        self.material_ext = {}  # what this material's extensions found (transmission, volume, ior)
        for fn, ext, ep in self.extensions_at("material", m, p):
            emission = fn(self, ext, ep, emission)
        btex = None if tex is None else self.texture_object(tex, f"{name}/baseColor")
        alpha = self.alpha_texture(m, p, name, base[3], tex)
        nmap = self.normal_map(m, p, name) if "normalTexture" in m else None
        trans = self.material_ext.get("transmission", 0.0)
        if trans > 0 and mr is not None:
            self.warn(f"{bp}.metallicRoughnessTexture", "a metallicRoughnessTexture on a transmissive material "
                      "(KHR_materials_transmission) is not supported yet: the metallic and roughness factors are used")
        if trans == 0 and "volume" in self.material_ext:
            self.warn(f"{p}.extensions.KHR_materials_volume", "a volume without KHR_materials_transmission (or "
                      "with a transmissionFactor of 0) lies behind an opaque surface: ignored")
        if trans > 0:
            mat = self.transmissive(name, base[:3], btex, metal, rough, trans, two_sided=two_sided, alpha=alpha,
                                    normal_map=nmap)
            medium = self.volume_medium(name)
            if medium is not None:
                self.media_of[id(mat)] = medium
        elif mr is not None:
            mat = self.metal_rough_textured(name, base[:3], btex, metal, rough, mr, f"{bp}.metallicRoughnessTexture",
                                            two_sided=two_sided, alpha=alpha, normal_map=nmap)
        else:
            mat = self.metal_rough(name, base[:3], btex, metal, rough, two_sided=two_sided, alpha=alpha,
                                   normal_map=nmap)
        if "occlusionTexture" in m:
            self.field(m, "occlusionTexture", p, "object")  # ignored: a path tracer computes occlusion
        etex = None  # emissiveTexture (sRGB) x emissiveFactor (x emissiveStrength): a textured area emitter
        if "emissiveTexture" in m and emission.max() > 0:
            et = self.texture(m, "emissiveTexture", p)
            if et is not None:
                etex = self.texture_object(et, f"{name}/emissive")
        self.materials[mi] = (mat, tuple(emission) if emission.max() > 0 else None, two_sided, etex)
        return self.materials[mi]

    def metal_rough(self, name, c, texture, metal, rough, **kw) -> Material:
        c = np.clip(np.asarray(c, np.float64), 0.0, 1.0)
        alpha = max(rough * rough, 1e-3)
        ggx = dict(self.WHITE_CONDUCTOR, alpha_x=alpha)
        comps = []
        if metal < 1:
            comps.append(Component("lambert", tuple((1 - metal) * (1 - self.F0_DIELECTRIC) * c),
                                   weight_texture=texture))
            comps.append(Component("rough_conductor", (1 - metal) * self.F0_DIELECTRIC, dict(ggx)))
        if metal > 0:
            comps.append(Component("rough_conductor", tuple(metal * c), dict(ggx), weight_texture=texture))
        return Material(name, type="bsdf", components=comps, **kw)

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

    def metal_rough_textured(self, name, c, btex, metal, rough, mr, where, **kw) -> Material:
        """metal_rough with the metallicRoughnessTexture per texel: roughness r(x) = factor * G(x) as a
        textured alpha = r(x)^2 (filtered r, then squared: exact), metallic m(x) = factor * B(x) as weight
        textures 1 - m(x) and m(x) (linear in B, so filtering them is exact). With a base colour texture
        too, the weights would be products of two filtered textures, which a weight texture cannot be:
        there metallic is averaged (warned)."""
        texels, filt, wrap = mr
        g, b = texels[..., 1].astype(np.float64), texels[..., 2].astype(np.float64)
        rt = texels
        if np.min(rough * g) ** 2 < self.ALPHA_MIN:  # clamp as metal_rough does (per texel, before filtering)
            rt = texels.copy()
            rt[..., 1] = np.maximum(g, np.sqrt(self.ALPHA_MIN) / max(rough, 1e-12)).astype(np.float32)
        rtex = self.texture_object((rt, filt, wrap), f"{name}/metallicRoughness") if rt is texels else \
            Texture(rt, filter=filt, wrap=wrap, name=f"{name}/roughness")
        alpha = TexturedParam(rtex, "g", scale=rough, square=True) if rough > 0 else self.ALPHA_MIN
        ggx = dict(self.WHITE_CONDUCTOR, alpha_x=alpha)
        c = np.clip(np.asarray(c, np.float64), 0.0, 1.0)
        m = metal * b
        if np.all(m == m.flat[0]) or btex is not None:
            if not np.all(m == m.flat[0]):
                self.warn(where, "per-texel metallic together with a baseColorTexture is not supported yet: the "
                          f"metallic channel is averaged into {float(m.mean()):.4g} (roughness is per texel)")
            mc = float(m.mean())
            comps = []
            if mc < 1:
                comps.append(Component("lambert", tuple((1 - mc) * (1 - self.F0_DIELECTRIC) * c),
                                       weight_texture=btex))
                comps.append(Component("rough_conductor", (1 - mc) * self.F0_DIELECTRIC, dict(ggx)))
            if mc > 0:
                comps.append(Component("rough_conductor", tuple(mc * c), dict(ggx), weight_texture=btex))
            return Material(name, type="bsdf", components=comps, **kw)
        ones = np.ones(texels.shape[:2] + (4,), np.float32)
        dielectric, metallic = ones.copy(), ones.copy()
        dielectric[..., :3] = (1.0 - m)[..., None]
        metallic[..., :3] = m[..., None]
        td = Texture(dielectric, filter=filt, wrap=wrap, name=f"{name}/1-metallic")
        tm = Texture(metallic, filter=filt, wrap=wrap, name=f"{name}/metallic")
        comps = []
        if np.any(m < 1):
            comps.append(Component("lambert", tuple((1 - self.F0_DIELECTRIC) * c), weight_texture=td))
            comps.append(Component("rough_conductor", self.F0_DIELECTRIC, dict(ggx), weight_texture=td))
        if np.any(m > 0):
            comps.append(Component("rough_conductor", tuple(c), dict(ggx), weight_texture=tm))
        return Material(name, type="bsdf", components=comps, **kw)

    def alpha_texture(self, m, p, name, factor, tex):
        """Material.alpha for alphaMode MASK (alpha thresholded at alphaCutoff into 0/1) or BLEND (alpha kept:
        hybridgi's stochastic cut-out opacity, not ordered blending), or None when opaque."""
        mode = self.field(m, "alphaMode", p, "str", "OPAQUE")
        if mode not in ("OPAQUE", "MASK", "BLEND"):
            self.fail(f"{p}.alphaMode", f"expected \"OPAQUE\", \"MASK\" or \"BLEND\", got {_short(mode)}")
        cutoff = self.field(m, "alphaCutoff", p, "number", 0.5, lo=0)
        if mode == "OPAQUE":
            return None
        if tex is None:
            a = np.full((1, 1), factor, np.float32)
            filt, wrap = "nearest", "clamp"
        else:
            a, filt, wrap = tex[0][..., 3] * np.float32(factor), tex[1], tex[2]
        if mode == "MASK":
            a = (a >= cutoff).astype(np.float32)
        if np.all(a >= 1):
            return None  # opaque everywhere: no traversal filter needed
        t = np.ones(a.shape + (4,), np.float32)
        t[..., 3] = a
        return Texture(t, filter=filt, wrap=wrap, name=f"{name}/alpha")

    def normal_map(self, m, p, name):
        nt = self.texture(m, "normalTexture", p, srgb=False)
        if nt is None:
            return None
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
        """One Texture per (decoded image, filter, wrap), shared by the materials that use it."""
        key = (id(tex[0]), tex[1], tex[2])
        if key not in self.texture_objects:
            self.texture_objects[key] = Texture(tex[0], filter=tex[1], wrap=tex[2], name=name)
        return self.texture_objects[key]

    def texture(self, o, key, path, srgb=True):
        """(linear RGBA texels (H, W, 4), filter, wrap) of the textureInfo o[key], or None (warned).
        RGB is decoded from sRGB when srgb; alpha is always linear."""
        info = self.field(o, key, path, "object")
        tp = f"{path}.{key}"
        ti = self.index(info, "index", tp, "textures")
        if self.field(info, "texCoord", tp, "int", 0, lo=0) != 0:
            self.warn(f"{tp}.texCoord", "only TEXCOORD_0 is loaded: the texture is looked up with TEXCOORD_0")
        for fn, ext, ep in self.extensions_at("textureInfo", info, tp):
            fn(self, ext, ep)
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
        return self.decoded[k], filt, wrap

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
