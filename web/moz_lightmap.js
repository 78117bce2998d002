// GLTFLoader plugin for the MOZ_lightmap material extension, as photonbake
// writes it:
//
//   materials[i].extensions.MOZ_lightmap = { index: <texture>, texCoord: 1, intensity: <float> }
//
// The lightmap is an 8-bit sRGB PNG. Its decoded (linear) value times
// `intensity` is V = E / pi: the outgoing radiance of a white Lambertian
// surface under the baked irradiance E. The colour to display is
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
//     metallicFactor is 1!) and minus the energy of the dielectric specular
//     lobe (F0 = 0.04, from the DFG LUT: about 4-6 %, larger at grazing
//     view angles).  The lightmap does not feed the specular lobe itself
//     (that only sees the environment map's radiance).
//   - MeshBasicMaterial (ShaderLib/meshbasic.glsl.js) also divides by pi:
//       indirectDiffuse += lightMapTexel.rgb * lightMapIntensity * RECIPROCAL_PI
// So in every case the light map texel is irradiance and we need
//   lightMapIntensity = intensity * PI,
// with the texture decoded as sRGB (colorSpace = SRGBColorSpace, flipY false
// as GLTFLoader sets for all glTF textures) and read through
// texture.channel = texCoord (1 -> geometry attribute `uv1` = TEXCOORD_1).
//
// To show exactly albedo * V, lightmapped materials are by default created as
// MeshLambertMaterial ({ shading: 'lambert' }): with no lights and no
// environment in the scene, its output is precisely albedo * lightmap *
// lightMapIntensity / pi (+ emissive).  { shading: 'standard' } keeps
// GLTFLoader's MeshStandardMaterial instead (only the light map is added),
// which shows the specular energy loss described above.
//
// Usage:
//   const loader = new GLTFLoader();
//   loader.register((parser) => new MozLightmapExtension(parser));
//   // after loading: gltf.userData.MOZ_lightmap = { materials: [...], count }
//   //                material.userData.MOZ_lightmap = { index, texCoord, intensity }

import { MeshLambertMaterial, SRGBColorSpace } from 'three';

export const MOZ_LIGHTMAP = 'MOZ_lightmap';

export class MozLightmapExtension {

	constructor( parser, { shading = 'lambert' } = {} ) {

		this.parser = parser;
		this.name = MOZ_LIGHTMAP;
		this.shading = shading;
		this.found = new Map(); // glTF material index -> extension object

	}

	_extensionOf( materialIndex ) {

		const def = this.parser.json.materials?.[ materialIndex ];
		return def?.extensions?.[ MOZ_LIGHTMAP ] ?? null;

	}

	// Called by GLTFLoader before it builds the material.
	getMaterialType( materialIndex ) {

		if ( this.shading !== 'lambert' || ! this._extensionOf( materialIndex ) ) return null;
		return MeshLambertMaterial;

	}

	// Called by GLTFLoader with the parameters it is about to pass to the
	// material constructor; the returned promise is awaited before that.
	extendMaterialParams( materialIndex, materialParams ) {

		const ext = this._extensionOf( materialIndex );
		if ( ! ext ) return Promise.resolve();
		if ( ext.index === undefined ) {

			console.warn( `MOZ_lightmap on material ${ materialIndex } has no texture index; ignored` );
			return Promise.resolve();

		}

		const intensity = ext.intensity ?? 1.0;
		const texCoord = ext.texCoord ?? 0;
		this.found.set( materialIndex, { index: ext.index, texCoord, intensity } );

		materialParams.lightMapIntensity = intensity * Math.PI;
		const pending = [
			// assignTexture clones the texture and sets .channel = texCoord when > 0.
			this.parser.assignTexture( materialParams, 'lightMap', { index: ext.index, texCoord }, SRGBColorSpace ),
		];

		if ( this.shading === 'lambert' ) {

			// MeshLambertMaterial has no metalness/roughness; drop them so three.js
			// does not warn. The metallicRoughnessTexture is assigned to the params
			// asynchronously by GLTFLoader, so remove those maps once it is loaded.
			delete materialParams.metalness;
			delete materialParams.roughness;
			const mr = this.parser.json.materials[ materialIndex ].pbrMetallicRoughness?.metallicRoughnessTexture;
			if ( mr !== undefined ) pending.push( this.parser.getDependency( 'texture', mr.index ) );

		}

		return Promise.all( pending ).then( () => {

			if ( this.shading === 'lambert' ) {

				delete materialParams.metalnessMap;
				delete materialParams.roughnessMap;

			}

		} );

	}

	// Annotate materials and the result, so viewers can report what was found.
	afterRoot( result ) {

		const json = this.parser.json;
		result.scene.traverse( ( object ) => {

			if ( ! object.isMesh ) return;
			for ( const material of Array.isArray( object.material ) ? object.material : [ object.material ] ) {

				const ref = this.parser.associations.get( material );
				if ( ref && this.found.has( ref.materials ) ) material.userData[ MOZ_LIGHTMAP ] = this.found.get( ref.materials );

			}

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
