// GLTFLoader plugin for the MOZ_lightmap material extension, as photonbake
// writes it:
//
//   materials[i].extensions.MOZ_lightmap = { index: <texture>, texCoord: 1, intensity: <float> }
//
// The lightmap is an 8-bit sRGB PNG. Its decoded (linear) value times
// `intensity` is V = E / pi: the outgoing radiance of a white Lambertian
// surface under the baked irradiance E. With `extras: { encoding: 'RGBM' }`
// the PNG is RGBM instead: linear RGB times alpha times `intensity` is V
// (the texture is read as linear, and the light-map shader code multiplies
// by the filtered alpha). The colour to display is
//
//   albedo * V,   albedo = baseColorFactor * baseColorTexture (linear)
//
// How three.js (checked against r187, node_modules/three 0.187.0) uses a
// light map, in src/renderers/shaders/ShaderChunk:
//   lights_fragment_maps.glsl.js:  irradiance += texture2D(lightMap, vLightMapUv).rgb * lightMapIntensity;
//   then the material's RE_IndirectDiffuse turns irradiance into radiance:
//   - MeshLambertMaterial (lights_lambert_pars_fragment.glsl.js):
//       indirectDiffuse += irradiance * BRDF_Lambert(diffuseColor)     // = irradiance * albedo / pi
//   - MeshStandardMaterial (lights_physical_pars_fragment.glsl.js, RE_IndirectDiffuse_Physical):
//       indirectDiffuse += irradiance * BRDF_Lambert(diffuseColor * (1 - metalness))
//                          * (1 - singleScattering - multiScattering)
//     i.e. the same albedo / pi, but times (1 - metalness) (glTF's default
//     metallicFactor is 1!) and minus the energy of the specular lobe
//     (computeMultiscattering with F0 = 0.04 and the DFG LUT; measured in
//     headless Chromium: -1.47 % head-on at roughness 1, more at grazing view
//     angles and lower roughness). The lightmap does not feed the specular
//     lobe itself (that only sees the environment map's radiance).
//   - MeshBasicMaterial (ShaderLib/meshbasic.glsl.js) also divides by pi:
//       indirectDiffuse += lightMapTexel.rgb * lightMapIntensity * RECIPROCAL_PI
// So in every case the light map texel is irradiance and we need
//   lightMapIntensity = intensity * PI,
// with the texture decoded as sRGB (colorSpace = SRGBColorSpace, flipY false
// as GLTFLoader sets for all glTF textures) and read through
// texture.channel = texCoord (1 -> geometry attribute `uv1` = TEXCOORD_1).
//
// To show exactly albedo * V, lightmapped materials are by default turned into
// MeshLambertMaterial ({ shading: 'lambert' }) once the scene is built
// (afterRoot; GLTFLoader's own KHR_materials_* plugins pick
// MeshPhysicalMaterial before any user plugin could choose a type, so the
// conversion happens afterwards): with no lights and no environment in the
// scene, its output is exactly albedo * lightmap * lightMapIntensity / pi
// (+ emissive). { shading: 'standard' } keeps the Standard/Physical material
// GLTFLoader built (only the light map is added): then the specular energy
// loss above applies (none with KHR_materials_specular specularFactor 0,
// which makes specularColor and specularF90 zero).
//
// Usage:
//   const loader = new GLTFLoader();
//   loader.register((parser) => new MozLightmapExtension(parser));
//   // after loading: gltf.userData.MOZ_lightmap = { count, total, materials: [...] }
//   //                material.userData.MOZ_lightmap = { index, texCoord, intensity }

import { LinearSRGBColorSpace, MeshLambertMaterial, ShaderChunk, SRGBColorSpace } from 'three';

export const MOZ_LIGHTMAP = 'MOZ_lightmap';

// Properties a Standard/Physical material shares with MeshLambertMaterial.
const LAMBERT_PROPS = [
	'name', 'color', 'map', 'opacity', 'transparent', 'alphaTest', 'alphaMap', 'side', 'depthWrite',
	'vertexColors', 'flatShading', 'emissive', 'emissiveMap', 'emissiveIntensity',
	'normalMap', 'normalMapType', 'normalScale', 'bumpMap', 'bumpScale', 'aoMap', 'aoMapIntensity',
	'lightMap', 'lightMapIntensity',
];

export class MozLightmapExtension {

	constructor( parser, { shading = 'lambert' } = {} ) {

		this.parser = parser;
		this.name = MOZ_LIGHTMAP;
		this.shading = shading;
		this.found = new Map(); // glTF material index -> { index, texCoord, intensity }

	}

	// Called by GLTFLoader with the parameters it is about to pass to the
	// material constructor; the returned promise is awaited before that.
	extendMaterialParams( materialIndex, materialParams ) {

		const ext = this.parser.json.materials?.[ materialIndex ]?.extensions?.[ MOZ_LIGHTMAP ];
		if ( ! ext ) return Promise.resolve();
		if ( ext.index === undefined ) {

			console.warn( `MOZ_lightmap on material ${ materialIndex } has no texture index; ignored` );
			return Promise.resolve();

		}

		const intensity = ext.intensity ?? 1.0;
		const texCoord = ext.texCoord ?? 0;
		const encoding = ext.extras?.encoding ?? 'sRGB';
		if ( encoding !== 'sRGB' && encoding !== 'RGBM' ) {

			console.warn( `MOZ_lightmap on material ${ materialIndex }: unknown encoding '${ encoding }'; read as sRGB` );

		}
		this.found.set( materialIndex, { index: ext.index, texCoord, intensity, encoding } );

		materialParams.lightMapIntensity = intensity * Math.PI; // texel = E / pi, three.js wants E
		// assignTexture clones the texture and sets .channel = texCoord when > 0
		// (channel 1 reads geometry attribute uv1, i.e. TEXCOORD_1).
		const space = encoding === 'RGBM' ? LinearSRGBColorSpace : SRGBColorSpace;
		return this.parser.assignTexture( materialParams, 'lightMap', { index: ext.index, texCoord }, space );

	}

	// Convert lightmapped materials to Lambert (unless shading 'standard') and
	// annotate materials and the result, so viewers can report what was found.
	afterRoot( result ) {

		const json = this.parser.json;
		const converted = new Map(); // original material -> replacement
		result.scene.traverse( ( object ) => {

			if ( ! object.isMesh ) return;
			const list = Array.isArray( object.material ) ? object.material : [ object.material ];
			const out = list.map( ( material ) => {

				const ref = this.parser.associations.get( material );
				const ext = ref && this.found.get( ref.materials );
				if ( ! ext ) return material;
				if ( this.shading !== 'lambert' || material.isMeshLambertMaterial ) {

					material.userData[ MOZ_LIGHTMAP ] = ext;
					if ( ext.encoding === 'RGBM' ) decodeRgbm( material );
					return material;

				}
				if ( ! converted.has( material ) ) {

					const lambert = new MeshLambertMaterial();
					for ( const key of LAMBERT_PROPS ) {

						const value = material[ key ];
						if ( value === undefined ) continue;
						if ( value && typeof value.clone === 'function' && ! value.isTexture ) lambert[ key ] = value.clone();
						else lambert[ key ] = value;

					}
					lambert.userData = { ...material.userData, [ MOZ_LIGHTMAP ]: ext, convertedFrom: material.type };
					if ( ext.encoding === 'RGBM' ) decodeRgbm( lambert );
					this.parser.associations.set( lambert, ref );
					converted.set( material, lambert );
					material.dispose();

				}
				return converted.get( material );

			} );
			object.material = Array.isArray( object.material ) ? out : out[ 0 ];

		} );
		result.userData = result.userData || {};
		result.userData[ MOZ_LIGHTMAP ] = {
			count: this.found.size,
			total: json.materials?.length ?? 0,
			materials: [ ...this.found ].map( ( [ i, e ] ) => ( { material: i, name: json.materials[ i ].name ?? null, ...e } ) ),
		};
		return null;

	}

}

// The light-map lookup of three.js's shaders (lights_fragment_maps for Lambert,
// Phong and Standard; meshbasic's own main) with the texel's RGB multiplied by
// its alpha: RGBM's decode.
const LIGHTMAP_TERM = 'lightMapTexel.rgb * lightMapIntensity';
const RGBM_TERM = 'lightMapTexel.rgb * lightMapTexel.a * lightMapIntensity';

function decodeRgbm( material ) {

	material.onBeforeCompile = ( shader ) => {

		const chunk = ShaderChunk.lights_fragment_maps.replaceAll( LIGHTMAP_TERM, RGBM_TERM );
		const source = shader.fragmentShader.replace( '#include <lights_fragment_maps>', chunk ).replaceAll( LIGHTMAP_TERM, RGBM_TERM );
		if ( ! source.includes( RGBM_TERM ) ) {

			console.error( `MOZ_lightmap: cannot decode RGBM for a ${ material.type } (three.js's light-map code changed)` );

		}
		shader.fragmentShader = source;

	};
	material.customProgramCacheKey = () => 'MOZ_lightmap_RGBM';

}
